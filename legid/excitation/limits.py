"""Joint limits of an excitation: the URDF's position, velocity and effort limits with margins.

A trajectory is tracked by a controller (``legid-record`` plays it with a PD around the
feed-forward inverse dynamics), so it keeps away from every limit: ``margin`` [rad] inside the
position range (at least :data:`POSITION_MARGIN_SHARE` of the range), :data:`VELOCITY_SHARE` of the
velocity limit and :data:`EFFORT_SHARE` of the effort limit for the rigid-body torque (the rest
is left to friction and feedback).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.model import RobotModel

FloatArray = NDArray[np.float64]

POSITION_MARGIN = 0.03  # [rad]
POSITION_MARGIN_SHARE = 0.03
VELOCITY_SHARE = 0.9
EFFORT_SHARE = 0.8
#: pinocchio's "no limit" is a huge number; anything beyond this is treated as unlimited.
_UNLIMITED = 1e10


@dataclass(frozen=True)
class JointLimits:
    """Limits a trajectory must keep, per joint (J,); inf where the URDF gives none.

    Attributes:
        lower, upper: usable position range [rad] (margins applied); −inf/inf: unlimited.
        velocity: |q̇| bound [rad/s]; acceleration: |q̈| bound [rad/s²]; effort: bound on the
            rigid-body torque [N·m] (shares applied).
        urdf_lower, urdf_upper, urdf_velocity, urdf_effort: the URDF's own values.
    """

    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    effort: FloatArray
    urdf_lower: FloatArray
    urdf_upper: FloatArray
    urdf_velocity: FloatArray
    urdf_effort: FloatArray

    @classmethod
    def from_model(cls, model: RobotModel, joints: Sequence[str], *,
                   max_acceleration: float | None = None) -> JointLimits:
        """The limits of ``joints`` from the URDF (via pinocchio), with the module's margins."""
        pm = model.pinocchio_model
        lo, hi, vel, eff = [], [], [], []
        for name in joints:
            j = pm.joints[pm.getJointId(name)]
            if j.nq == 1:
                lo.append(float(pm.lowerPositionLimit[j.idx_q]))
                hi.append(float(pm.upperPositionLimit[j.idx_q]))
            else:  # continuous joint (cos, sin): no position limit
                lo.append(-np.inf)
                hi.append(np.inf)
            vel.append(float(pm.velocityLimit[j.idx_v]))
            eff.append(float(pm.effortLimit[j.idx_v]))
        lower, upper = np.array(lo), np.array(hi)
        limited = (upper > lower) & (np.abs(lower) < _UNLIMITED) & (np.abs(upper) < _UNLIMITED)
        lower = np.where(limited, lower, -np.inf)
        upper = np.where(limited, upper, np.inf)
        span = np.where(limited, upper - lower, 0.0)
        margin = np.maximum(POSITION_MARGIN, POSITION_MARGIN_SHARE * span)
        margin = np.minimum(margin, 0.25 * span)
        velocity = np.array([v if 0 < v < _UNLIMITED else np.inf for v in vel])
        effort = np.array([e if 0 < e < _UNLIMITED else np.inf for e in eff])
        acc = np.inf if max_acceleration is None else float(max_acceleration)
        return cls(
            lower=lower + margin, upper=upper - margin,
            velocity=VELOCITY_SHARE * velocity,
            acceleration=np.full(len(joints), acc),
            effort=EFFORT_SHARE * effort,
            urdf_lower=lower, urdf_upper=upper, urdf_velocity=velocity, urdf_effort=effort,
        )

    @property
    def centre(self) -> FloatArray:
        """(J,) middle of the usable range (0 for unlimited joints) [rad]."""
        limited = np.isfinite(self.lower) & np.isfinite(self.upper)
        return np.where(limited, 0.5 * (np.where(limited, self.lower, 0.0)
                                        + np.where(limited, self.upper, 0.0)), 0.0)

    def violation(self, q: FloatArray, dq: FloatArray, ddq: FloatArray, tau: FloatArray
                  ) -> tuple[float, str]:
        """The worst relative excess over a limit of samples (T, J) (≤ 0 when all hold) and what
        it is, e.g. ``"velocity of joint 2"``."""
        checks = (
            ("position above the upper limit", q - self.upper, self.upper - self.lower),
            ("position below the lower limit", self.lower - q, self.upper - self.lower),
            ("velocity", np.abs(dq) - self.velocity, self.velocity),
            ("acceleration", np.abs(ddq) - self.acceleration, self.acceleration),
            ("effort", np.abs(tau) - self.effort, self.effort),
        )
        worst, what = -np.inf, ""
        for label, excess, scale in checks:
            finite = np.isfinite(scale) & (scale > 0)
            if not finite.any():
                continue
            rel = excess[:, finite] / np.asarray(scale)[finite]
            k = np.unravel_index(int(np.argmax(rel)), rel.shape)
            if rel[k] > worst:
                worst, what = float(rel[k]), f"{label} of joint {int(np.flatnonzero(finite)[k[1]])}"
        return worst, what
