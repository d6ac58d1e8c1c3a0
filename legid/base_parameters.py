"""Numerical base parameters (paper §3.2) with Definition 1 link assignment (§3.4).

The columns of a limb's regressor W are ordered proximal link first (within a link: the 10
inertial parameters in pinocchio's order, then the joint's friction terms). A QR factorisation of
the column-normalised W without pivoting marks column i independent when its distance from the
span of the columns before it, ``|r_ii|``, exceeds ``rtol · max_j |r_jj|``. Each dependent
column is then a combination of independent columns *before it*, ``W_d = W_i β``, so distal
parameters regroup onto proximal ones as in Table I: ``δ_b = δ_i + β δ_d``, i.e. ``δ_b = K δ``
with ``W δ = W_b δ_b`` and ``W_b = W[:, independent]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from legid.errors import IdentificationError
from legid.regressors import BaseMotion, LimbRegressor
from legid.schema import STANDARD_GRAVITY

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Default rank tolerance on the column-normalised R diagonal: sqrt(eps) ≈ 1.5e-8, well above the
# round-off of the regressors (≈1e-12 for the finite-difference momentum form) and below any
# excitation a real recording gives to an identifiable parameter.
DEFAULT_RTOL = float(np.sqrt(np.finfo(np.float64).eps))
# Coefficients of K below this (relative to the largest in the row) are round-off: they are left
# in K but do not count for Definition 1 and are not printed.
_TERM_RTOL = 1e-9


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters of one regressor: ``δ_b = K δ``.

    Attributes:
        standard_names: (p,) the standard parameter names, in the regressor's column order.
        names: (n_b,) ``"b01"``, ``"b02"``, ... in order of their leading column.
        combination: K, (n_b, p).
        independent: (n_b,) the standard column that leads each base parameter (coefficient 1).
        link: (n_b,) 1-based link of each base parameter (Definition 1: its smallest link).
        unidentifiable: standard parameters whose column is zero (they enter no base parameter).
        rank: n_b; tolerance: the relative tolerance used on |r_ii|.
        link_of_parameter: (p,) the 1-based link of each standard parameter.
    """

    standard_names: tuple[str, ...]
    names: tuple[str, ...]
    combination: FloatArray
    independent: NDArray[np.intp]
    link: IntArray
    unidentifiable: tuple[str, ...]
    rank: int
    tolerance: float
    link_of_parameter: IntArray

    def expressions(self) -> tuple[str, ...]:
        """Each base parameter as an expression of named standard parameters.

        Terms with equal coefficients are grouped, e.g.
        ``"LF_HAA_link.I_xx + LF_HFE_link.I_zz + 0.0025*(LF_HFE_link.m + LF_KFE_link.m)"``.
        Coefficients are printed with 6 significant digits (display only).
        """
        return tuple(_expression(row, self.standard_names) for row in self.combination)

    def reduce(self, W: ArrayLike) -> FloatArray:
        """Base regressor W_b: (..., p) -> (..., n_b), so that ``W δ = W_b (K δ)``."""
        w = np.asarray(W, dtype=np.float64)
        if w.shape[-1] != len(self.standard_names):
            raise IdentificationError(
                f"expected a regressor with {len(self.standard_names)} columns, found "
                f"{w.shape[-1]}; use the regressor these base parameters were computed from"
            )
        return w[..., self.independent]

    def values(self, standard: ArrayLike) -> FloatArray:
        """(n_b,) base parameter values ``K δ`` of a (p,) standard vector (or (..., p))."""
        d = np.asarray(standard, dtype=np.float64)
        return d @ self.combination.T

    def of_link(self, link: int) -> NDArray[np.intp]:
        """Indices of the base parameters about ``link`` (Definition 1)."""
        return np.flatnonzero(self.link == link)


def compute_base_parameters(
    W: ArrayLike,
    standard_names: Sequence[str],
    link_of_parameter: ArrayLike,
    *,
    rtol: float | None = None,
) -> BaseParameters:
    """Base parameters of a regressor.

    Args:
        W: (m, p) or (N, n, p) regressor rows (any form: inverse-dynamics or acceleration-free).
        standard_names: (p,) names of its columns.
        link_of_parameter: (p,) 1-based link index of each column.
        rtol: rank tolerance on the normalised |r_ii| (default :data:`DEFAULT_RTOL`).
    """
    w = np.asarray(W, dtype=np.float64)
    w = w.reshape(-1, w.shape[-1])
    names = tuple(standard_names)
    links = np.asarray(link_of_parameter, dtype=np.int64)
    p = w.shape[1]
    if len(names) != p or links.shape != (p,):
        raise IdentificationError(
            f"expected {p} names and links for a regressor of {p} columns, found "
            f"{len(names)} names and {links.shape} links"
        )
    if not np.all(np.isfinite(w)):
        raise IdentificationError("the regressor has NaN or infinite entries; check the signals")
    tol = DEFAULT_RTOL if rtol is None else float(rtol)
    order = np.argsort(links, kind="stable")  # proximal link first, column order within a link
    norms = np.linalg.norm(w, axis=0)
    scale = norms.max() if norms.size and norms.max() > 0 else 1.0
    nonzero = norms > tol * scale
    cols = order[nonzero[order]]
    if cols.size == 0:
        raise IdentificationError(
            "the regressor is zero: no parameter is excited; check the joint signals"
        )
    wn = w[:, cols] / norms[cols]
    r = scipy.linalg.qr(wn, mode="r", check_finite=False)[0]
    diag = np.abs(np.diag(r))[: cols.size]
    if diag.size < cols.size:  # fewer rows than columns
        diag = np.concatenate([diag, np.zeros(cols.size - diag.size)])
    indep_mask = diag > tol * diag.max()
    indep = cols[indep_mask]
    dep = cols[~indep_mask]
    # β from the QR of [W_i W_d]: W_d = W_i β with β = R11⁻¹ R12 (normalised columns).
    r2 = scipy.linalg.qr(w[:, np.concatenate([indep, dep])] / norms[np.concatenate([indep, dep])],
                         mode="r", check_finite=False)[0]
    n_b = indep.size
    beta_n = scipy.linalg.solve_triangular(r2[:n_b, :n_b], r2[:n_b, n_b:n_b + dep.size])
    beta = beta_n * norms[dep][None, :] / norms[indep][:, None]
    K = np.zeros((n_b, p))
    K[np.arange(n_b), indep] = 1.0
    K[:, dep] = beta
    base_links = np.array([_definition_1(row, links) for row in K], dtype=np.int64)
    width = max(2, len(str(n_b)))
    return BaseParameters(
        standard_names=names,
        names=tuple(f"b{i + 1:0{width}d}" for i in range(n_b)),
        combination=K,
        independent=indep.astype(np.intp),
        link=base_links,
        unidentifiable=tuple(names[j] for j in range(p) if not nonzero[j]),
        rank=int(n_b),
        tolerance=tol,
        link_of_parameter=links,
    )


def structural_excitation(
    regressor: LimbRegressor,
    *,
    moving_base: bool,
    n_samples: int = 200,
    seed: int = 0,
) -> FloatArray:
    """(n_samples, n, p) inverse-dynamics rows at random states (a generic excitation).

    Joint states are uniform in [−π, π] rad, [−3, 3] rad/s, [−10, 10] rad/s²; with
    ``moving_base`` the IMU reads random ω [rad/s], ω̇ [rad/s²] and f [m/s²] (normal, σ = 1, 5,
    10), else the body is fixed and upright (f = (0, 0, g) m/s² in the IMU frame).
    """
    rng = np.random.default_rng(seed)
    n = regressor.n_joints
    q = rng.uniform(-np.pi, np.pi, (n_samples, n))
    dq = rng.uniform(-3.0, 3.0, (n_samples, n))
    ddq = rng.uniform(-10.0, 10.0, (n_samples, n))
    if moving_base:
        base = BaseMotion(rng.normal(0, 1.0, (n_samples, 3)), rng.normal(0, 5.0, (n_samples, 3)),
                          rng.normal(0, 10.0, (n_samples, 3)))
    else:
        up = regressor.model.imu_rotation_in_base.T @ np.array([0.0, 0.0, STANDARD_GRAVITY])
        base = BaseMotion.fixed(n_samples, up)
    return regressor.inverse_dynamics(q, dq, ddq, base)


def structural_base_parameters(
    regressor: LimbRegressor,
    *,
    moving_base: bool,
    seed: int = 0,
    n_samples: int = 200,
    rtol: float | None = None,
) -> BaseParameters:
    """Base parameters under a random excitation (see :func:`structural_excitation`).

    Compare with the base parameters of a recording's own regressor: what a recording cannot
    identify shows up as fewer base parameters than the structural set.
    """
    W = structural_excitation(regressor, moving_base=moving_base, n_samples=n_samples, seed=seed)
    return compute_base_parameters(W, regressor.parameter_names, regressor.link_of_parameter,
                                   rtol=rtol)


def _significant(row: FloatArray) -> NDArray[np.bool_]:
    return np.asarray(np.abs(row) > _TERM_RTOL * np.abs(row).max())


def _definition_1(row: FloatArray, links: IntArray) -> int:
    return int(links[_significant(row)].min())


def _expression(row: FloatArray, names: Sequence[str]) -> str:
    terms = np.flatnonzero(_significant(row))
    groups: list[tuple[float, list[str]]] = []
    for j in terms:
        c = float(row[j])
        for coef, members in groups:
            if abs(c - coef) <= 1e-9 * max(abs(c), abs(coef)):
                members.append(names[int(j)])
                break
        else:
            groups.append((c, [names[int(j)]]))
    parts: list[str] = []
    for coef, members in groups:
        body = " + ".join(members)
        magnitude = abs(coef)
        if abs(magnitude - 1.0) <= 1e-9:
            text = body if len(members) == 1 or coef > 0 else f"({body})"
        else:
            text = f"{magnitude:.6g}*" + (body if len(members) == 1 else f"({body})")
        sign = "-" if coef < 0 else "+"
        parts.append(text if not parts and sign == "+" else f"{sign} {text}")
    return " ".join(parts)
