"""The E-B method: from the end link to the base link, one link's base parameters per step.

Paper §3.4, Eqs. 24–29. Joint s's equation contains only base parameters about links s..n
(Theorem 1) and all those about link s (Theorem 2). Step s (s = n, n−1, ..., 1) solves the
parameters of link s from joint s's rows alone, with the distal estimates already found moved
to the right-hand side::

    W_{s,s} δ_{b,s} = y_s − Σ_{k>s} W_{s,k} σ_{s,k}

The step of each parameter is read from the data, not only from its label: a parameter is
solved at the most distal joint whose rows contain its column (``column_zero_rtol``). When
that differs from the given link (Definition 1), a warning says so: a link-s parameter whose
column is zero in row s is *deferred* to the next step; one that appears in a row beyond its
link (Theorem 1 does not hold for the given labels, e.g. another choice of independent columns)
is solved at that row's step. A parameter that step s cannot determine (rank-deficient step) is
deferred too; one still undetermined after step 1 is unidentifiable.

Errors in variables: with the accumulator's error Grams ``D_s`` (see
``legid.identification.direct``), each step solves the corrected normal equations of its joint,
``(W_uᵀW_u − D_uu) δ_u = W_uᵀy − (W_uᵀW_k − D_uk) σ_k``, and so does every jackknife replicate
(with the error Gram of its own rows). A step whose corrected Gram is not definite keeps its plain
solve, and the warnings count those steps and replicates.

Uncertainty: each step's iid covariance propagates the substituted distal estimates,
``Cov_s = σ_s² A⁺A⁺ᵀ + (A⁺W_{s,>}) Cov_> (A⁺W_{s,>})ᵀ`` with cross-covariance
``−(A⁺W_{s,>}) Cov_>``; the reported (robust) covariance re-runs the whole recursion in the
delete-a-batch jackknife, which also captures noise correlated across joints.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.errors import IdentificationError
from legid.identification.accumulator import LimbAccumulator
from legid.identification.common import (
    RankPolicy,
    check_names,
    finish,
    joint_rss,
    name_list,
    weak_warnings,
    with_fallback_warning,
)
from legid.identification.linear import RANK_RTOL, lstsq_estimate, solve_lstsq
from legid.identification.result import MethodResult

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

COLUMN_ZERO_RTOL = 1e-10
"""A column whose norm in joint s's rows is below this fraction of that joint's largest column
norm is absent from joint s's equation (structural zeros are at round-off, ~1e-16)."""


@dataclass(frozen=True)
class _Step:
    joint: int  # 0-based row of the limb
    unknown: tuple[int, ...]  # parameter indices solved here
    known: tuple[int, ...]  # distal parameters substituted on the right-hand side
    rank: int


def solve_link_of(column_norms: FloatArray, *, rtol: float = COLUMN_ZERO_RTOL) -> IntArray:
    """(n_b,) 1-based most distal joint whose rows contain each column; 0 when none does.

    Args:
        column_norms: (n, n_b) from :meth:`LimbAccumulator.column_norms`.
    """
    row_max = column_norms.max(axis=1, keepdims=True)
    present = column_norms > rtol * row_max
    n = column_norms.shape[0]
    deepest = np.where(present, np.arange(1, n + 1)[:, None], 0)
    return np.asarray(deepest.max(axis=0), dtype=np.int64)


def _step_system(
    factor: FloatArray, step: _Step, x: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Step matrix and right-hand side in the joint's factor space (k rows)."""
    p = factor.shape[-1] - 1
    rhs = factor[:, p] - factor[:, list(step.known)] @ x[list(step.known)]
    return factor[:, list(step.unknown)], rhs


def _corrected_step(
    factor: FloatArray, error_gram: FloatArray, step: _Step, x: FloatArray
) -> FloatArray:
    """The step's unknowns from its joint's corrected normal equations.

    Raises:
        numpy.linalg.LinAlgError: the corrected Gram of the unknowns is not positive definite.
    """
    p = factor.shape[-1] - 1
    u, k = list(step.unknown), list(step.known)
    gram = factor.T @ factor
    G = gram[np.ix_(u, u)] - error_gram[np.ix_(u, u)]
    rhs = gram[u, p] - (gram[np.ix_(u, k)] - error_gram[np.ix_(u, k)]) @ x[k]
    d = np.sqrt(np.clip(np.diag(G), 0.0, None))
    d = np.where(d > 0, d, 1.0)
    A = np.linalg.cholesky(G / np.outer(d, d)).T * d[None, :]
    return lstsq_estimate(A, np.linalg.solve(A.T, rhs), rank=step.rank)


class _Fallbacks:
    """Counts the corrected solves that fell back to plain least squares."""

    def __init__(self) -> None:
        self.count = 0


def _replay(factors: FloatArray, plan: Sequence[_Step], p: int,
            error_gram: FloatArray | None = None,
            fallbacks: _Fallbacks | None = None) -> FloatArray:
    """Estimates (n_b,) of the E-B recursion ``plan`` on other data (same structure), corrected
    with ``error_gram`` (n, n_b, n_b) when given."""
    x = np.zeros(p)
    for step in plan:
        if error_gram is not None:
            try:
                x[list(step.unknown)] = _corrected_step(factors[step.joint],
                                                        error_gram[step.joint], step, x)
                continue
            except np.linalg.LinAlgError:
                if fallbacks is not None:
                    fallbacks.count += 1
        A, b = _step_system(factors[step.joint], step, x)
        x[list(step.unknown)] = lstsq_estimate(A, b, rank=step.rank)
    return x


def solve_eb(
    acc: LimbAccumulator,
    names: Sequence[str],
    link: Sequence[int] | IntArray,
    *,
    method: str = "eb",
    rank_rtol: float = RANK_RTOL,
    column_zero_rtol: float = COLUMN_ZERO_RTOL,
    on_rank_deficiency: RankPolicy = "mark",
    errors_in_variables: bool = True,
    jackknife: bool = True,
) -> MethodResult:
    """Base parameters of a limb by the E-B recursion (end link to base link).

    Args:
        acc: the limb's accumulated rows.
        names: (n_b,) base-parameter names in column order.
        link: (n_b,) 1-based link of every base parameter (Definition 1; joint s ↔ link s).
        method: label of the result (``"eb_accfree"`` on acceleration-free rows).
        rank_rtol: relative singular value (column-scaled) below which a direction is lost.
        column_zero_rtol: relative column norm below which a column is absent from a joint.
        on_rank_deficiency: ``"mark"`` (NaN and a warning) or ``"raise"``.
        errors_in_variables: correct each step with the accumulated error Grams (when the
            accumulator carries them); False solves plain least squares.
    """
    labels = check_names(acc, names)
    n, p = acc.n_joints, acc.n_params
    links = np.asarray(link)
    if links.shape != (p,) or not np.issubdtype(links.dtype, np.integer):
        raise IdentificationError(
            f"expected one integer link per base parameter ({p}), got shape {links.shape} of "
            f"{links.dtype}; pass BaseParameters.link"
        )
    if np.any((links < 1) | (links > n)):
        raise IdentificationError(
            f"links must be 1..{n} for a {n}-joint limb, found {sorted(set(links.tolist()))}; "
            "links are 1-based from the base link"
        )
    factors = acc.triangular_factors()
    where = solve_link_of(acc.column_norms(), rtol=column_zero_rtol)
    warnings: list[str] = []
    for j in np.flatnonzero(where < links):
        target = f"joint {where[j]}" if where[j] else "no joint"
        warnings.append(
            f"{method}: {labels[j]} (link {links[j]}) has a zero column in joint {links[j]}'s "
            f"equation; deferred to {target}"
        )
    for j in np.flatnonzero(where > links):
        warnings.append(
            f"{method}: {labels[j]} (link {links[j]}) appears in joint {where[j]}'s equation "
            f"(Theorem 1 does not hold for its label); solved at step {where[j]}"
        )

    x = np.zeros(p)
    covariance = np.zeros((p, p))
    plan: list[_Step] = []
    conditions = [float("nan")] * n
    solved_conditions = [float("nan")] * n
    step_names: list[tuple[str, ...]] = [()] * n
    known: list[int] = []
    deferred: list[int] = []
    for s in range(n, 0, -1):
        unknown = [int(j) for j in np.flatnonzero(where == s)] + deferred
        if not unknown:
            warnings.append(f"{method}: step {s} has no parameter to solve")
            continue
        step = _Step(joint=s - 1, unknown=tuple(unknown), known=tuple(known), rank=0)
        A, b = _step_system(factors[s - 1], step, x)
        sol = solve_lstsq(A, b, rank_rtol=rank_rtol)
        plan.append(_Step(s - 1, step.unknown, step.known, sol.rank))
        x[unknown] = sol.x
        conditions[s - 1] = sol.condition_raw
        solved_conditions[s - 1] = sol.condition_scaled
        warnings += weak_warnings(labels, unknown, sol.weak_directions, f"{method} step {s}")

        dof = max(int(acc.joint_rows[s - 1]) - sol.rank, 1)
        # Parameters not yet solved are zero in x and absent from joint s's rows.
        sigma2 = float(joint_rss(factors[s - 1 : s], x)[0]) / dof
        gain = sol.pinv @ factors[s - 1][:, known]
        cov_known = covariance[np.ix_(known, known)]
        covariance[np.ix_(unknown, unknown)] = (
            sigma2 * sol.pinv @ sol.pinv.T + gain @ cov_known @ gain.T
        )
        cross = -gain @ cov_known
        covariance[np.ix_(unknown, known)] = cross
        covariance[np.ix_(known, unknown)] = cross.T

        solved = [j for j, ok in zip(unknown, sol.estimable, strict=True) if ok]
        deferred = [j for j, ok in zip(unknown, sol.estimable, strict=True) if not ok]
        if deferred and s > 1:
            warnings.append(
                f"{method}: step {s} cannot determine {name_list(labels, deferred)}; deferred "
                f"to step {s - 1}"
            )
        known += solved
        step_names[s - 1] = tuple(labels[j] for j in solved)

    identifiable = np.zeros(p, dtype=bool)
    identifiable[known] = True
    grams = acc.batch_error_grams() if acc.has_errors and errors_in_variables else None
    if grams is not None:
        fitted_fallbacks = _Fallbacks()
        x = _replay(factors, plan, p, grams.sum(axis=0), fitted_fallbacks)
        if fitted_fallbacks.count:
            warnings.append(
                f"{method}: {fitted_fallbacks.count} of {len(plan)} steps have a corrected Gram "
                "matrix that is not positive definite; errors in variables not corrected there, "
                "those estimates biased towards zero"
            )
    replicate_fallbacks = _Fallbacks()

    def estimator(f: FloatArray, error_gram: FloatArray | None = None) -> FloatArray:
        return _replay(f, plan, p, error_gram, replicate_fallbacks)

    result = finish(
        acc=acc,
        method=method,
        names=labels,
        fitted=x,
        identifiable=identifiable,
        iid_covariance=covariance,
        estimator=estimator,
        condition_numbers=tuple(conditions),
        solved_condition_numbers=tuple(solved_conditions),
        steps=tuple(step_names),
        warnings=warnings,
        on_rank_deficiency=on_rank_deficiency,
        error_grams=grams,
        jackknife=jackknife,
    )
    return with_fallback_warning(result, replicate_fallbacks.count)
