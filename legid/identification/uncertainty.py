"""Autocorrelation-robust covariance: the delete-a-batch jackknife.

Residuals of filtered signals are strongly autocorrelated (a Savitzky–Golay or RTS-smoothed
signal at 1 kHz has far fewer independent samples than rows), so the textbook covariance
``σ² (WᵀW)⁻¹`` is too small. Here the rows are cut into K consecutive batches much longer than
the correlation length; the estimator is repeated K times, each time without one batch, and

    Cov = (K − 1)/K · Σ_g (θ̂₋g − θ̄)(θ̂₋g − θ̄)ᵀ

(Efron & Stein; the delete-a-group jackknife of cluster-robust inference). It is valid for any
estimator that is linear-ish in the data, including the E-B recursion with its substituted
distal estimates and any cross-joint correlation, because it re-runs the whole estimator. It is
slightly conservative (the jackknife variance is biased upwards, never downwards, to first order).

Each leave-one-out factor comes from prefix and suffix products of the batch factors, so the K
replicates cost O(K) small QR factorizations.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from legid.identification.factors import merge_factors

FloatArray = NDArray[np.float64]

MIN_BATCHES = 8
"""Fewest batches for which the jackknife covariance is computed (else iid errors are used)."""


def leave_one_out_factors(batches: FloatArray) -> list[FloatArray]:
    """Factors (n, k, k) of all rows but batch g, for every g of ``batches`` (K, n, k, k)."""
    K = batches.shape[0]
    prefix: list[FloatArray | None] = [None] * (K + 1)
    suffix: list[FloatArray | None] = [None] * (K + 1)
    for g in range(K):
        prev = prefix[g]
        prefix[g + 1] = batches[g] if prev is None else merge_factors(np.stack([prev, batches[g]]))
    for g in range(K - 1, -1, -1):
        nxt = suffix[g + 1]
        suffix[g] = batches[g] if nxt is None else merge_factors(np.stack([batches[g], nxt]))
    out: list[FloatArray] = []
    for g in range(K):
        parts = [f for f in (prefix[g], suffix[g + 1]) if f is not None]
        out.append(parts[0] if len(parts) == 1 else merge_factors(np.stack(parts)))
    return out


def jackknife_covariance(
    batches: FloatArray,
    estimator: Callable[..., FloatArray],
    error_grams: FloatArray | None = None,
) -> FloatArray:
    """Delete-a-batch jackknife covariance (p, p) of ``estimator(factors (n, k, k)) -> (p,)``.

    With ``error_grams`` (K, n, p', p') (see ``LimbAccumulator.batch_error_grams``) the estimator
    is called as ``estimator(factors, error_gram)`` with the error Gram of the same rows.
    """
    K = batches.shape[0]
    loo = leave_one_out_factors(batches)
    if error_grams is None:
        replicates = np.stack([estimator(f) for f in loo])
    else:
        total = error_grams.sum(axis=0)
        replicates = np.stack([estimator(f, total - error_grams[g]) for g, f in enumerate(loo)])
    deviations = replicates - replicates.mean(axis=0)
    return np.asarray((K - 1) / K * deviations.T @ deviations)
