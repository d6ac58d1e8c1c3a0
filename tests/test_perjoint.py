"""Per-joint row selection: each joint's torque equation where that joint moves
(``legid.sample_selection``), masked rows in the accumulator, and the end-to-end coverage on a
second robot."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from legid import AnalysisOptions, analyze
from legid.identification import LimbAccumulator, solve_direct, solve_eb
from legid.sample_selection import moving_samples, window_rows
from recorder.scenarios import ScenarioConfig
from tests.robot_files import A1, robot_file

#: |error| ≤ 3σ holds for 99.7 % of Gaussian estimates; the issue asks for ≥ 95 % per limb.
COVERAGE_MIN = 0.95


def _distance_to(events: np.ndarray, n: int) -> np.ndarray:
    """(n,) distance [samples] from every sample to the nearest of ``events`` (indices)."""
    if events.size == 0:
        return np.full(n, np.iinfo(np.int64).max)
    index = np.arange(n)
    pos = np.clip(np.searchsorted(events, index), 1, events.size - 1) if events.size > 1 else 0
    left = events[np.maximum(np.asarray(pos) - 1, 0)]
    right = events[np.asarray(pos)]
    return np.asarray(np.minimum(np.abs(index - left), np.abs(index - right)))


def test_each_joint_keeps_its_own_moving_samples() -> None:
    # Four joints at 0.5 Hz whose velocity reversals are out of step.
    t = np.arange(0.0, 10.0, 1e-3)
    dq = np.stack([np.sin(np.pi * t + phase) for phase in (0.0, 0.7, 1.9, 2.6)], axis=1)
    min_speed, margin = 0.05, 120
    mask = moving_samples(dq, min_speed=min_speed, margin=margin)
    assert mask.shape == dq.shape
    for s in range(4):
        slow = np.flatnonzero(np.abs(dq[:, s]) < min_speed)
        np.testing.assert_array_equal(mask[:, s], _distance_to(slow, t.size) > margin)
    # Each joint keeps ~70 % of the samples; "every joint moving" would keep far fewer.
    assert mask.mean(axis=0).min() > 0.65
    assert mask.all(axis=1).mean() < 0.4 * mask.mean(axis=0).min()
    # A margin around the other joints' reversals (sign changes) drops those too.
    cross = 30
    crossed = moving_samples(dq, min_speed=min_speed, margin=margin, cross_margin=cross)
    flips = [np.flatnonzero(np.diff(np.signbit(dq[:, k]))) for k in range(4)]
    for s in range(4):
        near = np.zeros(t.size, dtype=bool)
        for k in range(4):
            if k != s:
                # a flip between samples i and i + 1: both are reversal samples
                both = np.union1d(flips[k], flips[k] + 1)
                near |= _distance_to(both, t.size) <= cross
        np.testing.assert_array_equal(crossed[:, s], mask[:, s] & ~near)
    # No minimum speed: every row.
    assert moving_samples(dq, min_speed=0.0, margin=margin).all()


def _rows(rng: np.random.Generator, N: int, n: int, p: int) -> tuple[Any, Any, Any]:
    W = rng.standard_normal((N, n, p))
    Y = W @ rng.standard_normal(p) + 0.1 * rng.standard_normal((N, n))
    mask = rng.random((N, n)) > 0.35
    mask[500:1500, 0] = False  # a long stretch where joint 0 is still
    mask[2000:2100] = False
    W[~mask] = np.nan  # masked-out rows may be undefined
    Y[~mask] = np.nan
    return W, Y, mask


def _accumulate(W: Any, Y: Any, mask: Any, chunks: list[int]) -> LimbAccumulator:
    acc = LimbAccumulator(W.shape[1], W.shape[2])
    for lo, hi in itertools.pairwise([0, *np.cumsum(chunks).tolist()]):
        acc.add(W[lo:hi], Y[lo:hi], mask=mask[lo:hi])
    return acc


def test_masked_rows_are_the_rows_filtered_by_hand_in_any_chunking() -> None:
    rng = np.random.default_rng(7)
    N, n, p = 6000, 3, 5
    W, Y, mask = _rows(rng, N, n, p)
    one = _accumulate(W, Y, mask, [N])
    chunks = rng.integers(1, 400, size=40).tolist()
    many = _accumulate(W, Y, mask, [*chunks, N - sum(chunks)])
    for acc in (one, many):
        np.testing.assert_array_equal(acc.joint_rows, mask.sum(axis=0))
        assert acc.n_samples == N
        R = acc.triangular_factors()
        for s in range(n):  # ||R_s [x; -1]||² = Σ over joint s's kept rows only
            aug = np.column_stack([W[mask[:, s], s], Y[mask[:, s], s]])
            np.testing.assert_allclose(R[s].T @ R[s], aug.T @ aug, rtol=1e-10, atol=1e-9)
    # The batches are batches of samples: the same whatever the chunking, and bounded.
    assert many.block_rows == one.block_rows
    a, b = one.batch_factors(), many.batch_factors()
    assert a.shape == b.shape and a.shape[0] <= 41
    np.testing.assert_allclose(np.einsum("knij,knil->knjl", a, a),
                               np.einsum("knij,knil->knjl", b, b), rtol=1e-9, atol=1e-9)
    names = tuple(f"b{i}" for i in range(p))
    for solve in (lambda acc: solve_direct(acc, names),
                  lambda acc: solve_eb(acc, names, np.ones(p, dtype=int))):
        r1, r2 = solve(one), solve(many)
        np.testing.assert_allclose(r2.estimates, r1.estimates, rtol=1e-9)
        np.testing.assert_allclose(r2.std_errors, r1.std_errors, rtol=1e-7)
        np.testing.assert_allclose(r2.residual_rms, r1.residual_rms, rtol=1e-9)
    # residual RMS per joint over its own rows
    x = solve_direct(one, names).fitted_parameters
    for s in range(n):
        keep = mask[:, s]
        rms = np.sqrt(np.mean((W[keep, s] @ x - Y[keep, s]) ** 2))
        assert solve_direct(one, names).residual_rms[s] == pytest.approx(rms, rel=1e-9)


def test_a_mask_of_the_wrong_shape_is_refused() -> None:
    acc = LimbAccumulator(2, 3)
    with pytest.raises(Exception, match="row mask of shape"):
        acc.add(np.zeros((4, 2, 3)), np.zeros((4, 2)), mask=np.ones((4, 3), dtype=bool))


def test_acceleration_free_rows_need_the_joint_moving_over_their_window() -> None:
    moving = np.ones((9, 2), dtype=bool)
    moving[5, 1] = False
    bounds = np.array([0, 4, 8])  # windows 0..4 and 4..8; row r reaches sample r + 1
    valid = window_rows(moving, bounds)
    assert valid[:, 0].all()
    # joint 1: rows 0-3 (window 0, samples 0..4) fine; rows 4.. of window 1 reach sample 5 from
    # row 4 on (samples 4..r+1 ∋ 5 for r ≥ 4)
    np.testing.assert_array_equal(valid[:, 1], [True] * 4 + [False] * 4)


@pytest.mark.slow
def test_a_second_robot_realistic_hang_is_covered_per_limb(recorded: Any) -> None:
    """A1 (pybullet_data), realistic 10 s hang: per limb, direct's 3σ intervals hold the log's
    true base parameters for ≥ 95 % of them, and every joint keeps its own moving samples."""
    path: Path = recorded(ScenarioConfig(scenario="hang", profile="realistic", duration_s=10.0,
                                         seed=2, urdf=robot_file(A1)))
    analysis = analyze(path, AnalysisOptions(methods=("direct",)))
    assert len(analysis.limbs) == 4
    for name, limb in analysis.limbs.items():
        assert limb.true_values is not None and limb.joint_moving_fraction is not None
        result = limb.methods["direct"].result
        error = np.abs(result.estimates - limb.true_values)
        coverage = float(np.mean(error <= 3 * result.std_errors))
        assert coverage >= COVERAGE_MIN, (name, coverage)
        assert np.all(limb.joint_moving_fraction > 0.3), name
