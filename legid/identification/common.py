"""Pieces shared by the direct and E-B solvers: residuals, covariance choice, packaging."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from legid.errors import IdentificationError
from legid.identification.accumulator import LimbAccumulator
from legid.identification.result import MethodResult
from legid.identification.uncertainty import MIN_BATCHES, jackknife_covariance

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
RankPolicy = Literal["mark", "raise"]


def joint_rss(factors: FloatArray, x: FloatArray) -> FloatArray:
    """(n,) residual sum of squares ``||W_s x − y_s||²`` per joint from the factors (n, k, k)."""
    augmented = np.append(x, -1.0)
    return np.asarray(np.sum((factors @ augmented) ** 2, axis=1))


def check_names(acc: LimbAccumulator, names: Sequence[str]) -> tuple[str, ...]:
    """The names as a tuple, one per accumulated parameter."""
    out = tuple(str(n) for n in names)
    if len(out) != acc.n_params:
        raise IdentificationError(
            f"expected {acc.n_params} parameter names (one per regressor column), got "
            f"{len(out)}; pass the base parameters' names in column order"
        )
    return out


def name_list(names: tuple[str, ...], indices: Sequence[int] | NDArray[np.intp]) -> str:
    """``"a, b, c"`` for the given parameter indices."""
    return ", ".join(names[int(i)] for i in indices)


def weak_warnings(
    names: tuple[str, ...],
    columns: Sequence[int],
    weak: tuple[tuple[float, tuple[int, ...]], ...],
    where: str,
) -> list[str]:
    """One warning per weakly excited direction, naming its dominating parameters."""
    return [
        f"{where}: weakly excited direction (relative singular value {rel:.1e}) dominated by "
        f"{name_list(names, [columns[j] for j in dominant])}; their standard errors are large, "
        "excite these motions more"
        for rel, dominant in weak
    ]


def finish(
    *,
    acc: LimbAccumulator,
    method: str,
    names: tuple[str, ...],
    fitted: FloatArray,
    identifiable: BoolArray,
    iid_covariance: FloatArray,
    estimator: Callable[[FloatArray], FloatArray],
    condition_numbers: tuple[float, ...],
    solved_condition_numbers: tuple[float, ...],
    steps: tuple[tuple[str, ...], ...],
    warnings: list[str],
    on_rank_deficiency: RankPolicy,
    error_grams: FloatArray | None = None,
    jackknife: bool = True,
) -> MethodResult:
    """Robust covariance, NaN marking of unidentifiable parameters, and the result object.

    ``error_grams`` (K, n, p, p): the estimator is a corrected least squares that takes the error
    Gram of its rows as a second argument (see :func:`jackknife_covariance`). ``jackknife``
    False: only the estimate is wanted (an IMU-bias re-run), the covariance is the iid one.
    """
    lost = np.flatnonzero(~identifiable)
    if lost.size:
        message = (
            f"{method}: not identifiable from these data: {name_list(names, lost)}; excite "
            "those motions or remove the parameters from the base set"
        )
        if on_rank_deficiency == "raise":
            raise IdentificationError(message, parameters=tuple(names[i] for i in lost))
        warnings.append(message)
    factors = acc.triangular_factors()
    batches = acc.batch_factors()
    K = batches.shape[0]
    if not jackknife:
        covariance = iid_covariance.copy()
        n_batches, batch_rows = 0, 0
    elif K >= MIN_BATCHES:
        covariance = jackknife_covariance(batches, estimator, error_grams)
        n_batches, batch_rows = K, acc.block_rows
    else:
        covariance = iid_covariance.copy()
        n_batches, batch_rows = 0, 0
        warnings.append(
            f"{method}: only {K} batches of rows (fewer than {MIN_BATCHES}); standard errors "
            "assume independent residuals and are too small for filtered signals; record longer"
        )
    iid = iid_covariance.copy()
    for cov in (covariance, iid):
        cov[lost, :] = np.nan
        cov[:, lost] = np.nan
    estimates = np.where(identifiable, fitted, np.nan)
    residual_rms = np.sqrt(joint_rss(factors, fitted) / np.maximum(acc.joint_rows, 1))
    return MethodResult(
        method=method,
        names=names,
        estimates=estimates,
        std_errors=np.sqrt(np.diag(covariance)),
        covariance=covariance,
        condition_numbers=condition_numbers,
        residual_rms=residual_rms,
        n_samples=acc.n_samples,
        identifiable=identifiable,
        warnings=tuple(warnings),
        solved_condition_numbers=solved_condition_numbers,
        iid_std_errors=np.sqrt(np.diag(iid)),
        steps=steps,
        fitted_parameters=fitted,
        n_batches=n_batches,
        batch_rows=batch_rows,
    )


def with_fallback_warning(result: MethodResult, fallbacks: int) -> MethodResult:
    """``result`` with a warning when ``fallbacks`` of its jackknife replicates' corrected
    solves fell back to plain least squares (their standard errors mix both estimators)."""
    if not fallbacks:
        return result
    message = (
        f"{result.method}: {fallbacks} corrected solve(s) in its {result.n_batches} jackknife "
        "replicates fell back to plain least squares (a corrected Gram not positive definite); "
        "the standard errors mix the corrected and the plain estimator"
    )
    return dataclasses.replace(result, warnings=(*result.warnings, message))
