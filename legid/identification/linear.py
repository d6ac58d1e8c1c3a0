"""One column-scaled, rank-revealing least-squares solve ``min ||A x - b||``.

Columns are scaled to unit norm before the SVD so that the rank test compares directions, not
units (a mass column and a Coulomb column differ by orders of magnitude). A singular value below
``rank_rtol · σ_max`` of the scaled matrix counts as zero; a parameter is *estimable* when the
unit vector of its column is orthogonal to the resulting null space (its component in the null
space below ``ESTIMABLE_TOL``), in which case its value in the minimum-norm solution does not
depend on how the null space is filled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

RANK_RTOL = 1e-10
"""Relative singular value (column-scaled problem) below which a direction is not identified."""
WEAK_RTOL = 1e-4
"""Relative singular value below which a direction is reported as weakly excited."""
ESTIMABLE_TOL = 1e-6
"""Null-space component of a parameter's unit vector below which it is still estimable."""
DOMINANT_SHARE = 0.3
"""Share of a singular vector (|component|) above which a parameter is named in a warning."""


@dataclass(frozen=True)
class LstsqSolution:
    """Minimum-norm solution and diagnostics of ``min ||A x - b||``.

    Attributes:
        x: (p,) minimum-norm solution (in A's column units).
        rank: numerical rank of the column-scaled A.
        estimable: (p,) parameters determined by the data whatever fills the null space.
        pinv: (p, m) pseudo-inverse of A restricted to the retained rank (x = pinv b).
        condition_raw: σ_max / σ_min of A as given (the paper's figure).
        condition_scaled: σ_max / σ_min of A with unit-norm columns (inf when rank deficient).
        weak_directions: (relative singular value, indices of the dominating parameters) of every
            retained direction below ``WEAK_RTOL``.
    """

    x: FloatArray
    rank: int
    estimable: BoolArray
    pinv: FloatArray
    condition_raw: float
    condition_scaled: float
    weak_directions: tuple[tuple[float, tuple[int, ...]], ...]


def condition_number(A: FloatArray) -> float:
    """σ_max / σ_min of A (inf when σ_min is exactly zero or A has no columns)."""
    if A.shape[1] == 0:
        return float("nan")
    s = np.linalg.svd(A, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def lstsq_estimate(A: FloatArray, b: FloatArray, *, rank: int) -> FloatArray:
    """``solve_lstsq(A, b, rank=rank).x`` alone, computed the same way (the same numbers),
    without the condition numbers and the weak directions: for the jackknife's replicates."""
    m, p = A.shape
    norms = np.linalg.norm(A, axis=0)
    scale = np.where(norms > 0, norms, 1.0)
    U, s, Vt = np.linalg.svd(A / scale, full_matrices=m < p)
    Vr = Vt[:rank].T / scale[:, None]
    x: FloatArray = ((Vr / s[:rank]) @ U[:, :rank].T) @ b
    return x


def solve_lstsq(
    A: FloatArray, b: FloatArray, *, rank: int | None = None, rank_rtol: float = RANK_RTOL
) -> LstsqSolution:
    """Solve ``min ||A x - b||`` (A (m, p), b (m,)) with a relative rank test on scaled columns.

    ``rank`` forces the number of retained directions (used to repeat a solve on perturbed data
    with the structure decided on the full data).
    """
    m, p = A.shape
    norms = np.linalg.norm(A, axis=0)
    scale = np.where(norms > 0, norms, 1.0)
    U, s, Vt = np.linalg.svd(A / scale, full_matrices=m < p)
    if rank is None:
        rank = int(np.count_nonzero(s > rank_rtol * s[0])) if s.size and s[0] > 0 else 0
    Vr = Vt[:rank].T / scale[:, None]
    pinv = (Vr / s[:rank]) @ U[:, :rank].T

    x = pinv @ b
    null = Vt[rank:]
    null_share = np.linalg.norm(null, axis=0) if null.size else np.zeros(p)
    estimable = null_share <= ESTIMABLE_TOL
    weak: list[tuple[float, tuple[int, ...]]] = []
    for i in range(rank):
        rel = float(s[i] / s[0])
        if rel < WEAK_RTOL:
            dominant = np.flatnonzero(np.abs(Vt[i]) >= DOMINANT_SHARE)
            weak.append((rel, tuple(int(j) for j in dominant)))
    cond_scaled = float(s[0] / s[rank - 1]) if rank == p and rank > 0 else float("inf")
    return LstsqSolution(
        x=x,
        rank=rank,
        estimable=estimable,
        pinv=pinv,
        condition_raw=condition_number(A),
        condition_scaled=cond_scaled,
        weak_directions=tuple(weak),
    )
