"""The accumulator without batches (``LimbAccumulator(batches=False)``, the IMU-bias re-runs'),
and the batched one's long batches:
its factor gives the least-squares solution and residual of all rows, as numpy's ``lstsq``
of the stacked rows does, with columns that are zero for some joints (a joint's equation has
no term of the bodies outside its subtree), masks, chunks of any length, and pooling."""

from __future__ import annotations

import numpy as np

from legid.identification import LimbAccumulator


def _rows(rng: np.random.Generator, N: int, n: int, p: int) -> tuple[np.ndarray, np.ndarray]:
    W = rng.normal(size=(N, n, p))
    for s in range(n):  # joint s has no term in the first 3 s columns
        W[:, s, : 3 * s] = 0.0
    return W, rng.normal(size=(N, n))


def _solution(factor: np.ndarray) -> tuple[np.ndarray, float]:
    """Least squares from a factor R of [W | y]: x and the residual norm²."""
    k = factor.shape[0]
    x = np.linalg.lstsq(factor[:, : k - 1], factor[:, -1], rcond=None)[0]
    return x, float(np.sum((factor @ np.append(x, -1.0)) ** 2))


def test_single_factor_solves_as_lstsq() -> None:
    rng = np.random.default_rng(5)
    n, p = 3, 10
    W, y = _rows(rng, 1500, n, p)
    mask = rng.random((1500, n)) > 0.2
    single = LimbAccumulator(n, p, batches=False)
    batched = LimbAccumulator(n, p)
    for lo, hi in ((0, 7), (7, 700), (700, 1500)):
        single.add(W[lo:hi], y[lo:hi], mask=mask[lo:hi])
        batched.add(W[lo:hi], y[lo:hi], mask=mask[lo:hi])
    assert single.n_samples == 1500 and single.batch_factors().shape[0] == 1
    assert np.array_equal(single.joint_rows, mask.sum(axis=0))
    for s, (r1, r2) in enumerate(zip(single.triangular_factors(), batched.triangular_factors(),
                                     strict=True)):
        keep = mask[:, s]
        expected = np.linalg.lstsq(W[keep, s], y[keep, s], rcond=None)[0]
        residual = np.sum((W[keep, s] @ expected - y[keep, s]) ** 2)
        for factor in (r1, r2):
            x, rss = _solution(factor)
            assert np.allclose(x, expected, rtol=1e-10, atol=1e-12)
            assert np.isclose(rss, residual, rtol=1e-10)
        assert np.all(r1[: 3 * s] == 0.0) and np.all(r1[:, : 3 * s] == 0.0)


def test_pooled_single_factor() -> None:
    rng = np.random.default_rng(6)
    n, p = 2, 6
    parts = [_rows(rng, N, n, p) for N in (300, 500)]
    single, batched = LimbAccumulator(n, p, batches=False), LimbAccumulator(n, p)
    single.add(*parts[0])
    batched.add(*parts[1])
    pooled = LimbAccumulator.pooled([single, batched])
    assert pooled.n_samples == 800 and pooled.batch_factors().shape[0] == 1
    W = np.concatenate([parts[0][0], parts[1][0]])
    y = np.concatenate([parts[0][1], parts[1][1]])
    for s, factor in enumerate(pooled.triangular_factors()):
        expected = np.linalg.lstsq(W[:, s], y[:, s], rcond=None)[0]
        assert np.allclose(_solution(factor)[0], expected, rtol=1e-10, atol=1e-12)


def test_batched_factors_of_long_batches_solve_as_lstsq() -> None:
    """The batched accumulator's factors of long batches (topped up across chunks): every
    batch's factor, and their merge, give the least-squares solution of its rows; badly scaled
    columns, a column that is zero in the first rows only and a nearly collinear pair
    included."""
    rng = np.random.default_rng(7)
    n, p, N = 3, 8, 4000
    W, y = _rows(rng, N, n, p)
    W[:, :, 2] *= 1e4
    W[:, :, 5] *= 1e-4
    W[:1000, :, 7] = 0.0  # enters the support later
    # Batch 1, joint 1: two columns nearly collinear (condition ~1e8: Householder).
    W[700:1400, 1, 4] = 2.0 * W[700:1400, 1, 3] + 1e-8 * rng.normal(size=700)
    mask = rng.random((N, n)) > 0.1
    acc = LimbAccumulator(n, p, block_rows=700)
    for lo, hi in ((0, 100), (100, 500), (500, 2900), (2900, N)):
        acc.add(W[lo:hi], y[lo:hi], mask=mask[lo:hi])
    factors = acc.batch_factors()
    assert factors.shape[0] == 6  # 5 whole batches, the last 500 rows their own
    bounds = [0, 700, 1400, 2100, 2800, 3500, N]
    for b, factor in enumerate(factors):
        rows = slice(bounds[b], bounds[b + 1])
        for s in range(n):
            keep = mask[rows, s]
            Ws, ys = W[rows][keep, s], y[rows][keep, s]
            used = np.any(Ws != 0.0, axis=0)
            if (b, s) != (1, 1):
                expected = np.linalg.lstsq(Ws[:, used], ys, rcond=None)[0]
                R = factor[s][:, np.append(used, True)]
                x = np.linalg.lstsq(R[:, :-1], R[:, -1], rcond=None)[0]
                np.testing.assert_allclose(x, expected, rtol=1e-9, atol=1e-12)
            gram = np.column_stack([Ws, ys]).T @ np.column_stack([Ws, ys])
            np.testing.assert_allclose(factor[s].T @ factor[s], gram,
                                       rtol=1e-10, atol=1e-10 * np.abs(gram).max())
    for s, factor in enumerate(acc.triangular_factors()):
        if s == 1:
            continue  # batch 1's collinear columns: the Gram above is what holds
        keep = mask[:, s]
        used = np.any(W[keep, s] != 0.0, axis=0)
        R = factor[:, np.append(used, True)]
        x = np.linalg.lstsq(R[:, :-1], R[:, -1], rcond=None)[0]
        expected = np.linalg.lstsq(W[keep, s][:, used], y[keep, s], rcond=None)[0]
        np.testing.assert_allclose(x, expected, rtol=1e-9, atol=1e-12)
