"""A method's standard parameters (``consistent``): per body m, m·c, I and per joint friction,
with the prior they were regularized towards, the weight and the consistency of every body."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.identification.pseudo_inertia import BodyConsistency

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class WeightChoice:
    """How the regularization weight λ was chosen.

    Attributes:
        weight: the chosen λ (χ² units of the weighted residuals).
        shift: s(λ) = sqrt((D(θ(λ)) − D(θ(λ_min))) / (n κ)): the shift of the identifiable
            base parameters from the least-regularized fit, in standard errors, RMS over the
            principal directions of their confidence ellipsoid (≤ 1 by the rule).
        max_shift: the largest shift of a single base parameter, in its standard errors.
        path: (λ, s(λ)) of every weight evaluated, in evaluation order.
        rule: ``"shift_bound"`` (``legid.identification.consistent``), ``"fixed"`` (given) or
            ``"no_errors"`` (no finite standard error to measure shifts with: λ_min).
    """

    weight: float
    shift: float
    max_shift: float
    path: tuple[tuple[float, float], ...]
    rule: str


@dataclass(frozen=True)
class StandardEstimate:
    """Standard parameters θ̂ of one limb (their base parameters are K θ̂).

    Attributes:
        names: (p,) standard parameter names (``BaseParameters.standard_names``).
        values: (p,) θ̂ [SI]: inertial parameters about each joint frame (pinocchio's order)
            and the joint terms.
        std_errors: (p,) jackknife standard errors of θ̂ with the regularization's bias (those
            the data cannot see are the prior's: ~0); without the IMU-bias term.
        prior: (p,) θ₀ regularized towards (inconsistent prior bodies replaced).
        weight: the regularization weight and how it was chosen.
        bodies: the consistency checks of every body of θ̂.
    """

    names: tuple[str, ...]
    values: FloatArray
    std_errors: FloatArray
    prior: FloatArray
    weight: WeightChoice
    bodies: tuple[BodyConsistency, ...]

    @property
    def consistent(self) -> bool:
        """Every body physically consistent."""
        return all(b.consistent for b in self.bodies)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready content (``docs/json-output.md``; non-finite numbers become None)."""

        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return {
            "names": list(self.names),
            "values": [num(v) for v in self.values],
            "std_errors": [num(v) for v in self.std_errors],
            "prior": [num(v) for v in self.prior],
            "weight": num(self.weight.weight),
            "weight_rule": self.weight.rule,
            "weight_shift": num(self.weight.shift),
            "consistent": self.consistent,
            "bodies": [
                {"link": b.name, "mass": num(b.mass), "min_eigenvalue": num(b.min_eigenvalue),
                 "relative_min_eigenvalue": num(b.relative_min_eigenvalue),
                 "principal_moments": [num(v) for v in b.principal_moments],
                 "triangle_margin": num(b.triangle_margin), "consistent": b.consistent}
                for b in self.bodies
            ],
        }


__all__ = ["StandardEstimate", "WeightChoice"]
