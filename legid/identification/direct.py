"""Direct identification: one least-squares solve of all base parameters of a limb (Eq. 20).

All joints' rows are solved together. The joints' residual variances differ (a hip carries
larger torques and errors than a foot joint), so the rows are weighted by ``1/σ_s``: a first,
unweighted solve gives ``σ_s² = rss_s / (N_s − n_b/n)`` per joint (``N_s`` its own rows, see
``legid.sample_selection``), and the weighted solve with these fixed weights gives the
estimates (two-step feasible weighted least squares). The reported
condition number is that of the unweighted, unscaled ``W_b`` (the paper's 72); the solved one is
that of the weighted, column-scaled matrix.

Errors in variables: when the accumulator carries error Grams ``D_s = E[ΔW_sᵀΔW_s]`` (the
encoder's quantisation seen through the differentiation filter, see ``legid.encoder_noise``),
plain least squares is biased towards zero along the noisy directions (attenuation,
``E[WᵀW] = W₀ᵀW₀ + D``), by an amount that does not shrink with the log's length while the
standard errors do. Both solves are then corrected least squares, ``(Σ_s w_s² (W_sᵀW_s − D_s)) x
= Σ_s w_s² W_sᵀ y_s``, and so is every jackknife replicate (with the error Gram of its own rows).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.identification.accumulator import LimbAccumulator
from legid.identification.common import (
    RankPolicy,
    check_names,
    finish,
    joint_rss,
    weak_warnings,
    with_fallback_warning,
)
from legid.identification.linear import RANK_RTOL, LstsqSolution, lstsq_estimate, solve_lstsq
from legid.identification.result import MethodResult

FloatArray = NDArray[np.float64]


def stacked_system(factors: FloatArray, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Weighted stacked system (n·k, n_b), (n·k,) from per-joint factors (n, k, k)."""
    weighted = factors * weights[:, None, None]
    p = factors.shape[-1] - 1
    return weighted[:, :, :p].reshape(-1, p), weighted[:, :, p].reshape(-1)


def joint_weights(factors: FloatArray, x: FloatArray,
                  n_rows: int | NDArray[np.int64]) -> FloatArray:
    """(n,) ``1/σ_s`` from the residuals of ``x`` and each joint's rows ``n_rows`` (one count
    for every joint, or (n,)); equal weights when the data are exact."""
    n, k = factors.shape[0], factors.shape[-1]
    dof = np.maximum(np.asarray(n_rows, dtype=np.float64) - (k - 1) / n, 1.0)
    sigma = np.sqrt(joint_rss(factors, x) / dof)
    floor = 1e-12 * float(np.max(sigma)) if np.max(sigma) > 0 else 0.0
    if floor == 0.0:
        return np.ones(n)
    return np.asarray(1.0 / np.maximum(sigma, floor))


def corrected_system(
    factors: FloatArray, error_gram: FloatArray, weights: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Square system (p, p), (p,) with AᵀA = Σ w_s² (W_sᵀW_s − D_s) and Aᵀb = Σ w_s² W_sᵀy_s.

    Raises:
        numpy.linalg.LinAlgError: the corrected Gram matrix is not positive definite (the
            errors exceed the excitation along some direction).
    """
    p = factors.shape[-1] - 1
    w2 = weights**2
    gram = np.einsum("s,sij,sik->jk", w2, factors, factors)
    G = gram[:p, :p] - np.einsum("s,sij->ij", w2, error_gram)
    d = np.sqrt(np.clip(np.diag(G), 0.0, None))
    d = np.where(d > 0, d, 1.0)
    A = np.linalg.cholesky(G / np.outer(d, d)).T * d[None, :]
    b = np.linalg.solve(A.T, gram[:p, p])
    return A, b


@dataclass(frozen=True)
class WeightedRows:
    """The weighted (and, with error Grams, corrected) least-squares system of a limb.

    Attributes:
        weights: (n,) ``1/σ_s`` per joint from the first, unweighted (corrected) solve.
        error_grams: (K, n, n_b, n_b) the batches' error Grams when corrected, else None.
        A, b: the system: ``||A x − b||² = Σ_s w_s² ||W_s x − y_s||²`` (minus
            ``Σ_s w_s² xᵀD_s x`` when corrected) up to a constant.
        unweighted: the unweighted, uncorrected solve (its condition number is the paper's).
        warnings: what the construction noticed (a corrected Gram that is not definite).
    """

    weights: FloatArray
    error_grams: FloatArray | None
    A: FloatArray
    b: FloatArray
    unweighted: LstsqSolution
    warnings: tuple[str, ...]


def weighted_rows(
    acc: LimbAccumulator,
    *,
    method: str = "direct",
    rank_rtol: float = RANK_RTOL,
    errors_in_variables: bool = True,
) -> WeightedRows:
    """Direct's two-step weighting of the accumulated rows (and its errors-in-variables
    correction when the accumulator carries error Grams), shared by every method fitted to
    the same rows."""
    factors = acc.triangular_factors()
    n = acc.n_joints
    unweighted = solve_lstsq(*stacked_system(factors, np.ones(n)), rank_rtol=rank_rtol)
    warnings: list[str] = []
    grams = acc.batch_error_grams() if acc.has_errors and errors_in_variables else None
    first = unweighted.x
    if grams is not None:
        try:
            first = solve_lstsq(*corrected_system(factors, grams.sum(axis=0), np.ones(n)),
                                rank_rtol=rank_rtol).x
        except np.linalg.LinAlgError:
            grams = None
            warnings.append(
                f"{method}: the corrected Gram matrix is not positive definite (a lost "
                "parameter, or encoder errors beyond the excitation along some direction); "
                "errors in variables not corrected, estimates biased towards zero"
            )
    weights = joint_weights(factors, first, acc.joint_rows)
    if grams is None:
        A, b = stacked_system(factors, weights)
    else:
        A, b = corrected_system(factors, grams.sum(axis=0), weights)
    return WeightedRows(weights, grams, A, b, unweighted, tuple(warnings))


def solve_direct(
    acc: LimbAccumulator,
    names: Sequence[str],
    *,
    method: str = "direct",
    rank_rtol: float = RANK_RTOL,
    on_rank_deficiency: RankPolicy = "mark",
    errors_in_variables: bool = True,
    jackknife: bool = True,
) -> MethodResult:
    """All base parameters of a limb from all its joints' rows in one weighted solve.

    Args:
        acc: the limb's accumulated rows.
        names: (n_b,) base-parameter names in column order.
        method: label of the result (``"direct_accfree"`` on acceleration-free rows).
        rank_rtol: relative singular value (column-scaled) below which a direction is lost.
        on_rank_deficiency: ``"mark"`` returns with the lost parameters NaN and named in the
            warnings; ``"raise"`` raises :class:`~legid.errors.IdentificationError` naming them.
        errors_in_variables: subtract the accumulated error Grams (corrected least squares);
            False solves plain least squares on the same rows.
        jackknife: False when only the estimate is wanted (standard errors iid).
    """
    labels = check_names(acc, names)
    p = acc.n_params
    rows = weighted_rows(acc, method=method, rank_rtol=rank_rtol,
                         errors_in_variables=errors_in_variables)
    weights, grams, unweighted = rows.weights, rows.error_grams, rows.unweighted
    warnings = list(rows.warnings)
    A, b = rows.A, rows.b
    solution = solve_lstsq(A, b, rank_rtol=rank_rtol)
    rank = solution.rank

    fallbacks = [0]

    def estimator(f: FloatArray, error_gram: FloatArray | None = None) -> FloatArray:
        if error_gram is not None:
            try:
                return lstsq_estimate(*corrected_system(f, error_gram, weights), rank=rank)
            except np.linalg.LinAlgError:
                fallbacks[0] += 1  # this replicate's corrected Gram is not definite
        return lstsq_estimate(*stacked_system(f, weights), rank=rank)

    columns = list(range(p))
    warnings += weak_warnings(labels, columns, solution.weak_directions, method)
    result = finish(
        acc=acc,
        method=method,
        names=labels,
        fitted=solution.x,
        identifiable=solution.estimable,
        iid_covariance=solution.pinv @ solution.pinv.T,
        estimator=estimator,
        condition_numbers=(unweighted.condition_raw,),
        solved_condition_numbers=(solution.condition_scaled,),
        steps=(labels,),
        warnings=warnings,
        on_rank_deficiency=on_rank_deficiency,
        error_grams=grams,
        jackknife=jackknife,
    )
    return with_fallback_warning(result, fallbacks[0])
