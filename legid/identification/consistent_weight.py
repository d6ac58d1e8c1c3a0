"""The weight rule of ``consistent`` (``legid.identification.consistent``): the largest λ whose
θ(λ) raises the data term above the least-regularized fit's by at most n·κ in total and, for
every joint s, its own data term by at most κ·tr(G⁻¹G_s) (G the limb's information matrix of the
base parameters, G_s joint s's part: the shares sum to n·κ). The joint bound keeps the prior from
spending the whole budget on one joint's torque (docs/methods.md, "Weight")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.identification.consistent_problem import ConvexProgram
from legid.identification.standard import WeightChoice

FloatArray = NDArray[np.float64]

#: Search range of λ, relative to the number of rows (joints × samples).
WEIGHT_RANGE = (1e-6, 1e4)
#: Shift of the base parameters the weight rule allows, in standard errors (module doc).
MAX_SHIFT = 1.0
RULE = "shift_bound"
_BISECTIONS = 6


@dataclass(frozen=True)
class JointSystems:
    """Every joint's share of the data term, in the base parameters x.

    Attributes:
        grams: (n, n_b, n_b) G_s (weighted, corrected like the limb's rows): Σ_s G_s = AᵀA.
        moments: (n, n_b) g_s, with joint s's data term xᵀG_s x − 2 xᵀg_s + const.
    """

    grams: FloatArray
    moments: FloatArray

    @classmethod
    def from_factors(cls, factors: FloatArray, weights: FloatArray,
                     error_gram: FloatArray | None = None) -> JointSystems:
        """From the joints' factors (n, n_b + 1, n_b + 1) of ``[W_s | y_s]``, their weights
        (n,) and, when corrected, their summed error Grams (n, n_b, n_b)."""
        p = factors.shape[-1] - 1
        gram = np.einsum("s,sij,sik->sjk", weights**2, factors, factors)
        grams = gram[:, :p, :p]
        if error_gram is not None:
            grams = grams - weights[:, None, None] ** 2 * error_gram
        return cls(np.ascontiguousarray(grams), np.ascontiguousarray(gram[:, :p, p]))

    def rises(self, x: FloatArray, x_ref: FloatArray) -> FloatArray:
        """(n,) each joint's data-term rise from ``x_ref`` to ``x`` (n_b,) (χ² units)."""
        d = x - x_ref
        return np.asarray(np.einsum("i,sij,j->s", d, self.grams, d)
                          + 2.0 * (np.einsum("i,sij,j->s", d, self.grams, x_ref)
                                   - self.moments @ d))


def shift_threshold(gram: FloatArray, sigma: FloatArray) -> float:
    """τ = n·κ (χ² units): the data-term rise of a shift of the n base parameters by one of
    their standard errors ``sigma`` (n,), RMS over the principal directions of the data's
    information matrix ``gram`` (n, n) (AᵀA of the weighted rows, whose inverse is the iid
    covariance); κ = median_i (σ_i / σ_iid,i)² calibrates the iid errors to ``sigma``
    (the residuals of filtered signals are correlated: κ > 1)."""
    iid = np.sqrt(np.clip(np.diag(np.linalg.pinv(gram, hermitian=True)), 0.0, None))
    ratio = (sigma / np.where(iid > 0, iid, np.inf)) ** 2
    return float(sigma.size * np.median(ratio))


def joint_thresholds(gram: FloatArray, joints: JointSystems, usable: NDArray[np.int64],
                     threshold: float) -> FloatArray:
    """(n,) τ_s = (τ/n)·tr(G⁻¹G_s) over the ``usable`` base parameters: joint s's share of
    the total bound τ = n·κ (the shares sum to τ)."""
    inverse = np.linalg.pinv(gram[np.ix_(usable, usable)], hermitian=True)
    shares = np.einsum("ij,sji->s", inverse, joints.grams[np.ix_(np.arange(len(joints.grams)),
                                                                  usable, usable)])
    return np.asarray(threshold / usable.size * np.clip(shares, 0.0, None))


def choose_weight(program: ConvexProgram, K: FloatArray, sigma: FloatArray, gram: FloatArray,
                  n_rows: int, theta_ref: FloatArray,
                  joints: JointSystems | None = None) -> tuple[WeightChoice, FloatArray]:
    """λ by the shift rule (module doc) and θ at that λ, given the least-regularized fit
    ``theta_ref`` (at λ_min), direct's standard errors ``sigma`` (n_b,), the information
    matrix ``gram`` (n_b, n_b) of the weighted rows and, for the per-joint bounds, its joints'
    shares ``joints`` (None: the total bound only). Every θ(λ) is a Newton solve warm-started
    from the previous one: from the prior at λ_max down by decades until every bound holds,
    then bisection in log λ between the last λ that failed and the first that passed."""
    low, high = (r * max(n_rows, 1) for r in WEIGHT_RANGE)
    usable = np.flatnonzero(np.isfinite(sigma) & (sigma > 0))
    if not usable.size:
        return WeightChoice(low, 0.0, 0.0, ((low, 0.0),), "no_errors"), theta_ref
    threshold = MAX_SHIFT**2 * shift_threshold(gram[np.ix_(usable, usable)], sigma[usable])
    per_joint = (None if joints is None
                 else joint_thresholds(gram, joints, usable, threshold))
    floor = float(np.sum((program.R @ theta_ref - program.c) ** 2))
    x_ref = K @ theta_ref

    def shifts(theta: FloatArray) -> tuple[float, float]:
        rise = max(float(np.sum((program.R @ theta - program.c) ** 2)) - floor, 0.0)
        ratio = rise / threshold
        if joints is not None and per_joint is not None:
            joint_rise = np.clip(joints.rises(K @ theta, x_ref), 0.0, None)
            with np.errstate(divide="ignore", invalid="ignore"):
                joint_ratio = np.where(per_joint > 0, joint_rise / per_joint,
                                       np.where(joint_rise > 0, np.inf, 0.0))
            ratio = max(ratio, float(np.max(joint_ratio)))
        z = (K[usable] @ (theta - theta_ref)) / sigma[usable]
        return MAX_SHIFT * float(np.sqrt(ratio)), float(np.max(np.abs(z)))

    path: list[tuple[float, float]] = []
    best = (low, theta_ref, 0.0, 0.0)
    failed: tuple[float, FloatArray] | None = None
    weight, theta = high, program.newton(program.prior, high)
    while weight > low * 1.0001:
        shift, worst = shifts(theta)
        path.append((weight, shift))
        if shift <= MAX_SHIFT:
            best = (weight, theta, shift, worst)
            break
        failed = (weight, theta)
        weight /= 10.0
        theta = program.newton(theta, weight)
    for _ in range(_BISECTIONS if failed is not None and best[0] > low else 0):
        assert failed is not None
        middle = float(np.sqrt(best[0] * failed[0]))
        theta = program.newton(best[1], middle)
        shift, worst = shifts(theta)
        path.append((middle, shift))
        if shift <= MAX_SHIFT:
            best = (middle, theta, shift, worst)
        else:
            failed = (middle, theta)
    weight, theta, shift, worst = best
    return WeightChoice(weight, shift, worst, tuple(path), RULE), theta
