"""Unit tests of what makes a stream of blocks give the whole log's answer: the stride sample
(the same items whole or in pieces) and the acceleration-free carry (the same windows whole or
cut into blocks)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from legid.blocks import Block, acceleration_free_segments
from legid.regressors import window_boundaries
from legid.sampling import GyroValues, StrideSample
from legid.signals import ConditionedSignals, SavgolSettings

RATE_HZ = 1000.0
WINDOW_S = 0.05  # 50 samples


def _stream(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    index = np.sort(rng.choice(10 * n, size=n, replace=False)).astype(np.int64)
    return index, rng.standard_normal((n, 3))


@pytest.mark.parametrize("seed", range(5))
def test_a_stride_sample_keeps_the_same_items_whole_or_in_pieces(seed: int) -> None:
    index, omega = _stream(20_000, seed)
    whole: StrideSample[GyroValues] = StrideSample(limit=1000)
    whole.add(index, GyroValues(omega))
    pieces: StrideSample[GyroValues] = StrideSample(limit=1000)
    cuts = np.sort(np.random.default_rng(seed + 100).choice(index.size, 7, replace=False))
    for part in np.split(np.arange(index.size), cuts):
        pieces.add(index[part], GyroValues(omega[part]))
    a, va = whole.items()
    b, vb = pieces.items()
    assert va is not None and vb is not None
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(va.omega, vb.omega)
    # Every j-th item, j a power of two, at most `limit` of them, values aligned with indices.
    assert whole.stride & (whole.stride - 1) == 0 and a.size <= 1000 < 2 * a.size
    np.testing.assert_array_equal(a, index[:: whole.stride])
    np.testing.assert_array_equal(va.omega, omega[:: whole.stride])


def test_lazy_values_are_computed_only_for_the_kept_items() -> None:
    index, omega = _stream(5000, 9)
    asked: list[np.ndarray] = []

    def values(kept: np.ndarray) -> GyroValues:
        asked.append(kept)
        return GyroValues(omega[kept])

    sample: StrideSample[GyroValues] = StrideSample(limit=100)
    sample.add(index, values)
    kept, got = sample.items(below=int(index[2000]))
    assert got is not None
    assert asked[0].size <= 100
    np.testing.assert_array_equal(got.omega, omega[asked[0]][: kept.size])
    assert np.all(kept < index[2000])


def _signals(n: int) -> ConditionedSignals:
    t_ns = (np.arange(n) * 1_000_000).astype(np.int64)
    zeros = np.zeros((n, 1))
    return ConditionedSignals(
        t_ns=t_ns, t_s=t_ns * 1e-9, rate_hz=RATE_HZ, joint_names=("j",), q=zeros, dq=zeros,
        ddq=zeros, tau=zeros, omega=None, omega_dot=None, specific_force=None,
        imu_frame_id=None, settings=SavgolSettings(window_s=0.01), imu_settings=None)


def _windows(segments: list[tuple[int, int]], t_s: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) global samples of every acceleration-free window of the segments, sorted
    (a window integrated twice appears twice)."""
    out: list[tuple[int, int]] = []
    for a, b in segments:
        bounds = window_boundaries(t_s[a:b], WINDOW_S) + a
        out += list(zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True))
    return sorted(out)


def _whole(mask: np.ndarray, n_identification: int, min_length: int
           ) -> list[tuple[int, int]]:
    block = Block.whole(_signals(mask.size))
    spans, carry = acceleration_free_segments(
        block, mask, None, identification_end=n_identification, min_length=min_length,
        window_starts=lambda t: window_boundaries(t, WINDOW_S))
    assert carry is None
    return [(s.start, s.stop) for s in spans]


def _in_blocks(mask: np.ndarray, n_identification: int, min_length: int, size: int,
               guard: int, pad: int) -> list[tuple[int, int]]:
    """The segments a stream of ``size``-sample cores integrates (margins ``guard`` exact and
    ``pad`` read on each side), in global samples."""
    n = mask.size
    signals = _signals(n)
    out: list[tuple[int, int]] = []
    carry: int | None = None
    for c0 in range(0, n, size):
        c1 = min(c0 + size, n)
        lo, hi = max(0, c0 - pad), min(n, c1 + pad)
        local = _signals(hi - lo)
        local = ConditionedSignals(**{**local.__dict__, "t_s": signals.t_s[lo:hi]})
        block = Block(local, lo, slice(c0 - lo, c1 - lo),
                      slice(max(0, c0 - guard) - lo if c0 else 0,
                            (min(n, c1 + guard) if c1 < n else n) - lo), c1 == n)
        local_mask = mask[lo:hi].copy()
        local_mask[max(0, n_identification - lo):] = False
        spans, carry = acceleration_free_segments(
            block, local_mask, carry, identification_end=n_identification - lo,
            min_length=min_length, window_starts=lambda t: window_boundaries(t, WINDOW_S))
        out += [(s.start + lo, s.stop + lo) for s in spans]
    assert carry is None
    return out


@pytest.mark.parametrize("seed", range(6))
def test_blocks_integrate_the_windows_of_the_whole_log(seed: int) -> None:
    """Runs that outlive a block are carried: the windows integrated over every block are the
    whole log's windows, none lost, none doubled."""
    rng = np.random.default_rng(seed)
    n = 5000
    mask = np.zeros(n, dtype=bool)
    start = 0
    while start < n:  # runs of 1..900 samples (many longer than a block's margin)
        length, gap = int(rng.integers(1, 900)), int(rng.integers(1, 80))
        mask[start:start + length] = True
        start += length + gap
    n_identification = n if seed % 2 == 0 else int(rng.integers(n // 2, n))
    mask[n_identification:] = False
    t_s = _signals(n).t_s
    whole = _whole(mask, n_identification, min_length=5)
    blocks = _in_blocks(mask, n_identification, min_length=5, size=512, guard=120, pad=200)
    assert _windows(blocks, t_s) == _windows(whole, t_s)
    # The pieces of one run overlap by one sample (a shared window boundary), never more.
    ordered = sorted(blocks)
    assert all(b[0] >= a[1] - 1 for a, b in itertools.pairwise(ordered))


def test_runs_that_start_or_end_on_a_block_boundary_are_integrated_once() -> None:
    n, size = 4096, 512
    mask = np.zeros(n, dtype=bool)
    for a, b in ((512, 700), (1000, 1024), (1100, 1500), (1536, 1600), (2040, 2560),
                 (3072, 4096)):
        mask[a:b] = True
    t_s = _signals(n).t_s
    whole = _whole(mask, n, min_length=5)
    blocks = _in_blocks(mask, n, min_length=5, size=size, guard=120, pad=200)
    assert _windows(blocks, t_s) == _windows(whole, t_s)


def test_a_carry_outside_the_exact_part_is_an_error() -> None:
    n = 400
    mask = np.ones(n, dtype=bool)
    block = Block(_signals(n), 0, slice(100, 200), slice(90, 210), False)
    with pytest.raises(Exception, match="margins are too short"):
        acceleration_free_segments(block, mask, 300, identification_end=n, min_length=3,
                                   window_starts=lambda t: window_boundaries(t, WINDOW_S))
