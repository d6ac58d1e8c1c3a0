"""The accumulator's batch factors against the QR of each batch's own rows.

``LimbAccumulator.add`` stores the rows transposed and factors them in place
(``legid.identification.factors.triangular_transposed``); whatever the chunking, each whole batch's
factor must be the triangular factor of that batch's ``[W_s | y_s]`` rows (masked rows zero), up to
the signs of its rows.
"""

from __future__ import annotations

import numpy as np
import pytest

from legid.identification import LimbAccumulator
from legid.identification.factors import merge_factors, merge_pairs, triangular_transposed

N_JOINTS, N_PARAMS, BATCH = 3, 9, 64


def _signed(r: np.ndarray) -> np.ndarray:
    """``r`` with every row's diagonal made non-negative (the factor's free signs)."""
    signs = np.where(np.diagonal(r, axis1=-2, axis2=-1) < 0, -1.0, 1.0)
    return r * signs[..., :, None]


@pytest.mark.parametrize("chunks", [[640], [50, 14, 200, 376], [1, 63, 64, 65, 447]])
def test_batch_factors_are_the_qr_of_each_batch(chunks: list[int]) -> None:
    rng = np.random.default_rng(len(chunks))
    total = sum(chunks)
    W = rng.normal(size=(total, N_JOINTS, N_PARAMS))
    y = rng.normal(size=(total, N_JOINTS))
    keep = rng.random((total, N_JOINTS)) > 0.3
    W[~keep] = np.nan  # masked rows may be undefined
    acc = LimbAccumulator(N_JOINTS, N_PARAMS, block_rows=BATCH)
    start = 0
    for size in chunks:
        acc.add(W[start:start + size], y[start:start + size], mask=keep[start:start + size])
        start += size
    factors = acc.batch_factors()
    assert factors.shape[0] == total // BATCH
    for b, factor in enumerate(factors):
        rows = slice(b * BATCH, (b + 1) * BATCH)
        for s in range(N_JOINTS):
            aug = np.column_stack([W[rows, s], y[rows, s]])
            aug[~keep[rows, s]] = 0.0
            expected = np.linalg.qr(aug, mode="r")
            assert np.allclose(_signed(factor[s]), _signed(expected), rtol=0, atol=1e-12)


def test_transposed_factors_and_merges_equal_numpy_qr() -> None:
    rng = np.random.default_rng(5)
    for m, k in [(200, 7), (7, 7), (3, 7)]:  # tall, square, fewer rows than columns
        A = rng.normal(size=(2, m, k))
        A[1, :, [0, 4]] = 0.0  # columns without a term (a body outside a joint's subtree)
        got = triangular_transposed(np.ascontiguousarray(np.swapaxes(A, 1, 2)))
        for a, r in zip(A, got, strict=True):
            expected = np.zeros((k, k))
            expected[: min(m, k)] = np.linalg.qr(a, mode="r")
            assert np.allclose(_signed(r), _signed(expected), rtol=0, atol=1e-12)
    parts = np.triu(rng.normal(size=(3, 2, 5, 5)))  # 3 consecutive factors of 2 joints
    merged = merge_factors(parts)
    for s in range(2):
        expected = np.linalg.qr(np.concatenate(list(parts[:, s])), mode="r")
        assert np.allclose(_signed(merged[s]), _signed(expected), rtol=0, atol=1e-12)
    pairs = merge_pairs(np.concatenate([parts[:2], parts[1:]]))  # (0, 1) and (1, 2)
    for pair, (a, b) in zip(pairs, [(0, 1), (1, 2)], strict=True):
        for s in range(2):
            expected = np.linalg.qr(np.concatenate([parts[a, s], parts[b, s]]), mode="r")
            assert np.allclose(_signed(pair[s]), _signed(expected), rtol=0, atol=1e-12)
