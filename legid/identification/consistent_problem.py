"""The convex program of the ``consistent`` method, for one limb and one regularization weight.

Over the limb's standard parameters θ (per body the 10 inertial parameters φ_k, then the joint
terms f), with the data's least-squares system reduced to ``||R θ − c||²`` (R (p, p)):

    minimize   ||R θ − c||² + λ Σ_k d(J(φ_k) ‖ J(φ₀,k)) + ρ ||f − f₀||²
    subject to J(φ_k) ⪰ ε J(φ₀,k)   for every body k
               f_i ≥ 0             for viscous, Coulomb friction and rotor inertia

with d the log-det divergence (``legid.identification.pseudo_inertia``). Each body is whitened
by its prior, ``J̃_k = L_k⁻¹ J(φ_k) L_k⁻ᵀ`` (``J(φ₀,k) = L_k L_kᵀ``), so that d = −log det J̃_k +
tr J̃_k − 4 and the constraint is J̃_k ⪰ ε·1: every body's variables are of order one whatever
its size, and the compiled problem does not depend on the prior (it enters through the
parameters), so one compilation serves every limb of the same shape. ρ is a ridge far below the
data's curvature that only fixes joint terms the data cannot see (friction is not regularized
towards the prior: URDFs rarely know it).

:class:`ConvexProgram` solves it with cvxpy and Clarabel (:meth:`ConvexProgram.solve`), and
refines or re-solves it by Newton's method from a nearby solution (:meth:`ConvexProgram.newton`):
the objective is smooth and strictly convex inside the constraints and infinite on the boundary
of J ⪰ 0, so a damped Newton iteration that keeps every J̃_k ⪰ ε·1 and holds the friction terms
that sit on their bound converges in a few steps; the jackknife replicates use it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid.errors import IdentificationError
from legid.identification.pseudo_inertia import BASIS, from_pseudo_inertia, pseudo_inertia
from legid.schema import INERTIAL_PARAMETER_SUFFIXES, JOINT_PARAMETER_SUFFIXES

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: ε of the constraint J ⪰ ε J₀: every body keeps at least this fraction of its prior's
#: pseudo-inertia along every direction (strict consistency with a margin).
MIN_EIGENVALUE_RATIO = 1e-6
#: Joint terms constrained to be ≥ 0 (viscous and Coulomb friction, rotor inertia).
NONNEGATIVE_TERMS = ("fv", "fc", "ia")
#: Ridge on the joint terms, relative to the largest diagonal entry of RᵀR.
RIDGE_RTOL = 1e-9
#: Clarabel's tolerances (its defaults are 1e-8).
SOLVER_SETTINGS = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}
_NEWTON_ITERATIONS = 60
_NEWTON_TOL = 1e-13
_NEWTON_ATOL = 1e-12


@dataclass(frozen=True)
class StandardLayout:
    """Where the bodies and the joint terms are in a limb's standard parameter vector.

    Attributes:
        names: (p,) the standard parameter names.
        bodies: the body (link) names, base to tip.
        inertial: (n_bodies, 10) indices of each body's φ in θ.
        terms: indices of the joint terms (fv, fc, fo, ia) in θ.
        nonnegative: (len(terms),) True where the term is constrained ≥ 0.
    """

    names: tuple[str, ...]
    bodies: tuple[str, ...]
    inertial: IntArray
    terms: IntArray
    nonnegative: NDArray[np.bool_]

    @classmethod
    def from_names(cls, names: Sequence[str]) -> StandardLayout:
        """From names ``"<link>.<m|mc_x|...>"`` and ``"<joint>.<fv|fc|fo|ia>"`` (the order of
        ``LimbRegressor.parameter_names``: each body's ten parameters together, in order)."""
        labels = tuple(str(n) for n in names)
        bodies: dict[str, list[int]] = {}
        terms: list[int] = []
        nonnegative: list[bool] = []
        for i, name in enumerate(labels):
            owner, _, suffix = name.rpartition(".")
            if suffix in INERTIAL_PARAMETER_SUFFIXES:
                bodies.setdefault(owner, []).append(i)
            elif suffix in JOINT_PARAMETER_SUFFIXES:
                terms.append(i)
                nonnegative.append(suffix in NONNEGATIVE_TERMS)
            else:
                raise IdentificationError(
                    f"standard parameter {name!r} is neither inertial "
                    f"({', '.join(INERTIAL_PARAMETER_SUFFIXES)}) nor a joint term "
                    f"({', '.join(JOINT_PARAMETER_SUFFIXES)}); pass the regressor's names"
                )
        for body, index in bodies.items():
            expected = [labels.index(f"{body}.{s}") if f"{body}.{s}" in labels else -1
                        for s in INERTIAL_PARAMETER_SUFFIXES]
            if -1 in expected or expected != sorted(index):
                raise IdentificationError(
                    f"body {body!r} does not have its ten inertial parameters in pinocchio's "
                    f"order ({', '.join(INERTIAL_PARAMETER_SUFFIXES)}); pass the regressor's names"
                )
        return cls(
            names=labels,
            bodies=tuple(bodies),
            inertial=np.array([bodies[b] for b in bodies], dtype=np.intp).reshape(-1, 10),
            terms=np.array(terms, dtype=np.intp),
            nonnegative=np.array(nonnegative, dtype=bool),
        )


@dataclass(frozen=True)
class Whitening:
    """Per-body Cholesky factors of the prior's pseudo-inertia and the map to θ.

    Attributes:
        factors: (n_bodies, 4, 4) L_k with J(φ₀,k) = L_k L_kᵀ.
        to_theta: (p, 16·n_bodies + n_terms) G with θ = G z, z = [vec J̃_1, ..., vec J̃_n, f]
            (column-major vec).
    """

    factors: FloatArray
    to_theta: FloatArray


def whitening(layout: StandardLayout, prior: FloatArray) -> Whitening:
    """The whitening of ``layout``'s bodies by the prior θ₀ (p,) (every prior body PD)."""
    n_bodies, n_terms = len(layout.bodies), layout.terms.size
    factors = np.linalg.cholesky(pseudo_inertia(prior[layout.inertial]))
    G = np.zeros((len(layout.names), 16 * n_bodies + n_terms))
    units = np.eye(16).reshape(16, 4, 4).transpose(0, 2, 1)  # column-major unit matrices
    for k in range(n_bodies):
        L = factors[k]
        G[layout.inertial[k], 16 * k : 16 * (k + 1)] = from_pseudo_inertia(
            L @ units @ L.T).T
    G[layout.terms, 16 * n_bodies + np.arange(n_terms)] = 1.0
    return Whitening(np.asarray(factors, dtype=np.float64), G)


@dataclass(frozen=True)
class _Compiled:
    """A cvxpy problem with its parameters and variables (cvxpy is imported on first use:
    it takes seconds to import)."""

    problem: Any
    data: Any
    target: Any
    weight: Any
    ridge: Any
    terms_prior: Any
    bodies: tuple[Any, ...]
    terms: Any


@cache
def _compiled(p: int, n_bodies: int, nonnegative: tuple[bool, ...]) -> _Compiled:
    """The parametrized (DPP) problem of a limb shape; compiled on first solve, then reused."""
    import cvxpy as cp

    n_terms = len(nonnegative)
    bodies = tuple(cp.Variable((4, 4), symmetric=True) for _ in range(n_bodies))
    terms = cp.Variable(n_terms) if n_terms else None
    parts = [cp.vec(J, order="F") for J in bodies] + ([terms] if terms is not None else [])
    z = cp.hstack(parts)
    data = cp.Parameter((p, 16 * n_bodies + n_terms))
    target = cp.Parameter(p)
    weight = cp.Parameter(nonneg=True)
    ridge = cp.Parameter(nonneg=True)  # √ρ
    terms_prior = cp.Parameter(max(n_terms, 1))  # √ρ f₀
    divergence = sum((cp.trace(J) - cp.log_det(J) for J in bodies),  # type: ignore[no-untyped-call]
                     cp.Constant(0.0))
    objective = cp.sum_squares(data @ z - target) + weight * divergence
    constraints = [J >> MIN_EIGENVALUE_RATIO * np.eye(4) for J in bodies]
    if terms is not None:
        objective = objective + cp.sum_squares(ridge * terms - terms_prior)
        bounded = np.flatnonzero(nonnegative)
        if bounded.size:
            constraints.append(terms[bounded] >= 0)
    problem = cp.Problem(cp.Minimize(objective), constraints)
    return _Compiled(problem, data, target, weight, ridge, terms_prior, bodies, terms)


class ConvexProgram:
    """The problem of one limb: its reduced data system, prior and layout (see module doc).

    Args:
        layout: the limb's standard parameter layout.
        prior: (p,) θ₀; every body's pseudo-inertia must be positive definite.
        R, c: the data term ``||R θ − c||²`` (R (p, p), c (p,)), in the units of the weighted
            residuals (χ²).
    """

    def __init__(self, layout: StandardLayout, prior: FloatArray, R: FloatArray,
                 c: FloatArray) -> None:
        self.layout = layout
        self.prior = np.asarray(prior, dtype=np.float64)
        self.white = whitening(layout, self.prior)
        self.prior_inverse = np.linalg.inv(pseudo_inertia(self.prior[layout.inertial]))
        self.R, self.c = R, c
        curvature = np.sum(R**2, axis=0)
        self.ridge = RIDGE_RTOL * float(curvature.max()) if curvature.size else 0.0

    # ------------------------------------------------------------------ objective
    def objective(self, theta: FloatArray, weight: float, R: FloatArray | None = None,
                  c: FloatArray | None = None) -> float:
        """The objective at θ (inf outside J ⪰ ε J₀), with the data (R, c) or this problem's."""
        R = self.R if R is None else R
        c = self.c if c is None else c
        J = pseudo_inertia(theta[self.layout.inertial])
        white = self._whitened(J)
        eig = np.linalg.eigvalsh(white)
        if np.any(eig <= MIN_EIGENVALUE_RATIO):
            return float("inf")
        f = theta[self.layout.terms] - self.prior[self.layout.terms]
        divergence = float(np.sum(eig - np.log(eig) - 1.0))
        return float(np.sum((R @ theta - c) ** 2) + weight * divergence
                     + self.ridge * np.sum(f**2))

    def _whitened(self, J: FloatArray) -> FloatArray:
        L = self.white.factors
        return np.asarray(np.linalg.solve(L, np.linalg.solve(L, J).transpose(0, 2, 1)))

    # ------------------------------------------------------------------ solvers
    def solve(self, weight: float) -> FloatArray:
        """θ (p,) minimizing the objective for ``weight`` λ ≥ 0, with cvxpy and Clarabel.

        Raises:
            IdentificationError: the solver did not reach an optimal solution.
        """
        import cvxpy as cp

        layout = self.layout
        prog = _compiled(len(layout.names), len(layout.bodies), tuple(layout.nonnegative))
        # The solver sees the objective divided by σ_max(R G)²: data curvature ≤ 1.
        data = self.R @ self.white.to_theta
        scale = float(np.linalg.norm(data, 2)) or 1.0
        prog.data.value = data / scale
        prog.target.value = self.c / scale
        prog.weight.value = float(weight) / scale**2
        root = float(np.sqrt(self.ridge)) / scale
        prog.ridge.value = root
        prog.terms_prior.value = (root * self.prior[layout.terms] if layout.terms.size
                                  else np.zeros(1))
        try:
            prog.problem.solve(solver=cp.CLARABEL, **SOLVER_SETTINGS)
        except cp.error.SolverError as err:
            raise IdentificationError(
                f"consistent: the conic solver failed at weight {weight:.3g} ({err}); the data "
                "or the prior is badly scaled: check the prior URDF's inertials"
            ) from err
        if prog.problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            raise IdentificationError(
                f"consistent: the conic solver ended with status {prog.problem.status!r} at "
                f"weight {weight:.3g}; check the prior URDF's inertials"
            )
        parts = [np.asarray(J.value).reshape(-1, order="F") for J in prog.bodies]
        if prog.terms is not None:
            parts.append(np.asarray(prog.terms.value).reshape(-1))
        theta = self.white.to_theta @ np.concatenate(parts)
        # Clarabel stops at a relative gap of 1e-8; the bounded terms may sit a hair below 0.
        bounded = layout.terms[layout.nonnegative]
        theta[bounded] = np.maximum(theta[bounded], 0.0)
        return np.asarray(theta)

    def newton(self, theta0: FloatArray, weight: float, R: FloatArray | None = None,
               c: FloatArray | None = None) -> FloatArray:
        """θ minimizing the objective with data (R, c) (default: this problem's), by damped
        Newton steps from the feasible ``theta0``; bounded terms at 0 in ``theta0`` stay 0."""
        R = self.R if R is None else R
        c = self.c if c is None else c
        layout = self.layout
        theta = np.array(theta0, dtype=np.float64)
        bounded = layout.terms[layout.nonnegative]
        value = self.objective(theta, weight, R, c)
        if not np.isfinite(value):
            raise IdentificationError(
                "consistent: the Newton start is outside the consistent set (internal error)"
            )
        RtR, Rtc = R.T @ R, R.T @ c
        for _ in range(_NEWTON_ITERATIONS):
            g_all, H_all = self._gradient_hessian(theta, weight, RtR, Rtc)
            # Projected Newton: bounded terms at 0 whose gradient or Newton step pushes them
            # below stay there (active set); the others that cross land on the bound.
            held = bounded[(theta[bounded] <= 0.0) & (g_all[bounded] >= 0.0)]
            for _ in range(bounded.size + 1):
                free = np.setdiff1d(np.arange(theta.size), held)
                g, H = g_all[free], H_all[np.ix_(free, free)]
                scale = np.sqrt(np.clip(np.diag(H), 1e-300, None))
                step = -np.linalg.solve(H / np.outer(scale, scale), g / scale) / scale
                pushed = np.isin(free, bounded) & (theta[free] <= 0.0) & (step < 0.0)
                if not pushed.any():
                    break
                held = np.union1d(held, free[pushed])
            decrement = float(-g @ step)
            # The objective's round-off grows with λ (its divergence term is λ × O(1) sums).
            tolerance = _NEWTON_TOL * max(1.0, abs(value)) + _NEWTON_ATOL * (1.0 + weight)
            if decrement <= tolerance:
                break
            t, candidate, new = 1.0, theta, value
            while t > 1e-12:
                candidate = theta.copy()
                candidate[free] += t * step
                candidate[bounded] = np.maximum(candidate[bounded], 0.0)
                new = self.objective(candidate, weight, R, c)
                if new <= value + 1e-4 * float(g_all @ (candidate - theta)):
                    break
                t *= 0.5
            else:
                break
            theta, value, decrease = candidate, new, value - new
            if decrease <= tolerance:
                break
        return theta

    def _gradient_hessian(self, theta: FloatArray, weight: float, RtR: FloatArray,
                          Rtc: FloatArray) -> tuple[FloatArray, FloatArray]:
        layout = self.layout
        g = 2.0 * (RtR @ theta - Rtc)
        H = 2.0 * RtR.copy()
        J = pseudo_inertia(theta[layout.inertial])
        J_inv = np.linalg.inv(J)
        index = layout.inertial
        # d/dφ_i [−log det J + tr(J₀⁻¹ J)] = tr((J₀⁻¹ − J⁻¹) E_i);
        # d²/dφ_i dφ_j [−log det J] = tr(J⁻¹ E_i J⁻¹ E_j); every body at once.
        g[index] += weight * np.einsum("kab,iba->ki", self.prior_inverse - J_inv, BASIS)
        P = np.einsum("kab,ibc->kiac", J_inv, BASIS)
        H[index[:, :, None], index[:, None, :]] += weight * np.einsum("kiab,kjba->kij", P, P)
        f = layout.terms
        g[f] += 2.0 * self.ridge * (theta[f] - self.prior[f])
        H[f, f] += 2.0 * self.ridge
        return g, H

    def hessian(self, theta: FloatArray, weight: float) -> FloatArray:
        """(p, p) Hessian of the objective at θ (bounded terms at 0 included as free)."""
        return self._gradient_hessian(theta, weight, self.R.T @ self.R, self.R.T @ self.c)[1]
