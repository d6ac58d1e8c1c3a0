"""Direct identification: one least-squares solve of all base parameters of a limb (Eq. 20).

All joints' rows are solved together. The joints' residual variances differ (a hip carries
larger torques and errors than a foot joint), so the rows are weighted by ``1/σ_s``: a first,
unweighted solve gives ``σ_s² = rss_s / (N − n_b/n)`` per joint, and the weighted solve with these
fixed weights gives the estimates (two-step feasible weighted least squares). The reported
condition number is that of the unweighted, unscaled ``W_b`` (the paper's 72); the solved one is
that of the weighted, column-scaled matrix.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from legid.identification.accumulator import LimbAccumulator
from legid.identification.common import (
    RankPolicy,
    check_names,
    finish,
    joint_rss,
    weak_warnings,
)
from legid.identification.linear import RANK_RTOL, solve_lstsq
from legid.identification.result import MethodResult

FloatArray = NDArray[np.float64]


def _stack(factors: FloatArray, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Weighted stacked system (n·k, n_b), (n·k,) from per-joint factors (n, k, k)."""
    weighted = factors * weights[:, None, None]
    p = factors.shape[-1] - 1
    return weighted[:, :, :p].reshape(-1, p), weighted[:, :, p].reshape(-1)


def joint_weights(factors: FloatArray, x: FloatArray, n_samples: int) -> FloatArray:
    """(n,) ``1/σ_s`` from the residuals of ``x``; equal weights when the data are exact."""
    n, k = factors.shape[0], factors.shape[-1]
    dof = max(n_samples - (k - 1) / n, 1.0)
    sigma = np.sqrt(joint_rss(factors, x) / dof)
    floor = 1e-12 * float(np.max(sigma)) if np.max(sigma) > 0 else 0.0
    if floor == 0.0:
        return np.ones(n)
    return np.asarray(1.0 / np.maximum(sigma, floor))


def solve_direct(
    acc: LimbAccumulator,
    names: Sequence[str],
    *,
    method: str = "direct",
    rank_rtol: float = RANK_RTOL,
    on_rank_deficiency: RankPolicy = "mark",
) -> MethodResult:
    """All base parameters of a limb from all its joints' rows in one weighted solve.

    Args:
        acc: the limb's accumulated rows.
        names: (n_b,) base-parameter names in column order.
        method: label of the result (``"direct_accfree"`` on acceleration-free rows).
        rank_rtol: relative singular value (column-scaled) below which a direction is lost.
        on_rank_deficiency: ``"mark"`` returns with the lost parameters NaN and named in the
            warnings; ``"raise"`` raises :class:`~legid.errors.IdentificationError` naming them.
    """
    labels = check_names(acc, names)
    factors = acc.triangular_factors()
    n, p = acc.n_joints, acc.n_params
    unweighted = solve_lstsq(*_stack(factors, np.ones(n)), rank_rtol=rank_rtol)
    weights = joint_weights(factors, unweighted.x, acc.n_samples)
    A, b = _stack(factors, weights)
    solution = solve_lstsq(A, b, rank_rtol=rank_rtol)
    rank = solution.rank

    def estimator(f: FloatArray) -> FloatArray:
        return solve_lstsq(*_stack(f, weights), rank=rank).x

    columns = list(range(p))
    warnings = weak_warnings(labels, columns, solution.weak_directions, method)
    return finish(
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
    )
