"""A trotting controller for the ``trot`` scenario: gait timing, foot trajectories, joint PD with
feed-forward.

Structure (one control step, every simulation step):

1. **Gait timing.** Legs are paired on the diagonals (hip in front-left with hind-right, ...):
   pair A has phase offset 0, pair B ½. Each leg is in stance for ``duty`` of the ``period_s``
   cycle, in swing for the rest, so with ``duty > ½`` all four feet touch the ground around each
   exchange. The robot first stands (``stand_s``), then the gait and the forward speed are ramped
   in over ``ramp_s``.
2. **Foot trajectories** in a *heading frame* (origin at the base link, z up, x along the base's
   heading): a stance foot slides back at the commanded speed, a swing foot comes forward on a
   cycloid with a raised-cosine lift of ``step_height_m``; the touchdown point gets the Raibert
   correction ``k_v (v − v_cmd)`` from the base's velocity. The targets are used in the base
   frame as if the base were level, so that the stance legs hold it parallel to the ground
   (rotating them by the actual roll and pitch would leave the attitude unrestrained).
3. **Joint-level feedback + feed-forward.** Damped least-squares inverse kinematics of each leg
   (on legid's own foot kinematics, the contact point of a spherical foot), a null-space pull
   towards the standing posture for redundant legs; then
   ``τ = kp (q_d − q) + kd (q̇_d − q̇) + G_leg(q) − Jᵀ Rᵀ F_d + friction(q̇_d)``, where F_d shares the
   robot's weight among the stance legs (smoothly around lift-off and touchdown) and G_leg is the
   leg's own gravity torque from the decoupled limb regressor with the true parameters.

The controller reads the simulator's true base state (a real robot would use its state
estimator); the recorded log only carries the sensors.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid.errors import SimulationError, UsageError
from legid.friction import FrictionModel
from legid.model import FootSphere, RobotModel
from legid.regressors import BaseMotion, LimbRegressor
from recorder.sim import GRAVITY

FloatArray = NDArray[np.float64]

_IK_ITERATIONS = 1  # per control step, warm-started: differential IK
_IK_DAMPING = 1e-3  # [m] damped least squares
_LIMIT_MARGIN = 0.02  # [rad] IK targets stay this far inside the joint limits
_WEIGHT_BLEND = 0.15  # share of a stance phase over which a leg takes or gives its load
_STABILITY_MARGIN = 0.25  # spectral radius allowed for dt·M⁻¹K_d and dt²·M⁻¹K_p (2 and 4: unstable)


@dataclass(frozen=True)
class TrotParameters:
    """The trot's timing and size.

    Attributes:
        period_s: gait cycle [s]. duty: share of the cycle a foot is on the ground (½ < duty < 1).
        step_height_m: swing lift [m]. speed_m_s: commanded forward speed [m/s].
        stand_s: standing time before the gait starts [s]. ramp_s: ramp of lift and speed [s].
        height_fraction: standing height of the base as a share of the legs' straight length.
        bandwidth_hz: joint PD bandwidth for the load a stance leg carries [Hz].
        raibert_gain: touchdown correction per velocity error [s].
        foot_friction: Coulomb friction coefficient of foot and ground [-].
    """

    period_s: float = 0.6
    duty: float = 0.6
    step_height_m: float = 0.08
    speed_m_s: float = 0.3
    stand_s: float = 1.0
    ramp_s: float = 1.5
    height_fraction: float = 0.85
    bandwidth_hz: float = 3.0
    raibert_gain: float = 0.1
    foot_friction: float = 1.0

    def validate(self) -> None:
        """Raise :class:`UsageError` for a gait that cannot work."""
        if not 0.5 < self.duty < 1.0:
            raise UsageError(f"trot duty must be in (0.5, 1), got {self.duty}")
        if self.period_s <= 0 or self.step_height_m < 0 or self.stand_s < 0 or self.ramp_s < 0:
            raise UsageError(
                f"trot period, step height, stand and ramp times must be positive; got "
                f"{self.period_s} s, {self.step_height_m} m, {self.stand_s} s, {self.ramp_s} s"
            )
        if not 0.3 < self.height_fraction < 1.0:
            raise UsageError(f"standing height fraction must be in (0.3, 1), got "
                             f"{self.height_fraction}")

    def describe(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def parse_stand_pose(text: str, names: Sequence[str]) -> dict[str, float]:
    """``"KEY=rad;..."`` (joint names or name suffixes such as ``KFE``) -> joint name -> [rad]."""
    values: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in text.split(";"))):
        key, sep, value = item.partition("=")
        try:
            angle = float(value)
        except ValueError as err:
            raise UsageError(f"--stand-pose item {item!r}: expected KEY=radians") from err
        if not sep:
            raise UsageError(f"--stand-pose item {item!r}: expected KEY=radians")
        matched = [n for n in names if n == key or n.endswith(key)]
        if not matched:
            raise UsageError(f"--stand-pose key {key!r} matches no joint; joints: {list(names)}")
        for name in matched:
            values[name] = angle
    return values


def _sqrtm(a: FloatArray) -> FloatArray:
    """Square root of a symmetric positive definite matrix."""
    w, v = np.linalg.eigh(a)
    return np.asarray((v * np.sqrt(np.clip(w, 0.0, None))) @ v.T)


class _Leg:
    """One leg: its columns, kinematics, gait phase offset and nominal foot position."""

    def __init__(
        self, model: RobotModel, name: str, columns: list[int], sphere: FootSphere,
        true_parameters: Mapping[str, float],
    ) -> None:
        self.name = name
        self.columns = columns
        self.sphere = sphere
        self.regressor = LimbRegressor(
            model, name, friction=FrictionModel(False, False), rotation=False
        )
        self.parameters = self.regressor.true_parameters(true_parameters)
        self.n = len(columns)
        self.phase_offset = 0.0
        self.nominal = np.zeros(3)  # foot contact point target at standing, heading frame [m]

    def contact(self, q: FloatArray, up_in_base: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(3,) contact point and (3, n) its Jacobian in the base frame at leg angles q (n,)."""
        p, jac = self.regressor.foot_kinematics(
            q[None], self.sphere.center, offset_in_base=-self.sphere.radius * up_in_base
        )
        return p[0], jac[0]

    def gravity(self, q: FloatArray, up_in_base: FloatArray) -> FloatArray:
        """(n,) joint torques [N·m] holding the leg still at q under gravity (base at rest)."""
        base = BaseMotion.fixed(1, GRAVITY * up_in_base)
        zeros = np.zeros((1, self.n))
        rows = self.regressor.inverse_dynamics(q[None], zeros, zeros, base)[0]
        return np.asarray(rows @ self.parameters)


class TrotController:
    """Trotting gait on joint torques (see the module docstring).

    Args:
        model: the robot model (limbs, feet, kinematics).
        joint_names: (J,) the simulator's joint order, the order of every array.
        true_parameters: the robot's standard parameters by name (gravity feed-forward).
        total_mass: [kg]. lower, upper: (J,) joint limits [rad] (upper ≤ lower: none).
        dt: control period = simulation step [s].
        friction: (fv, fc, fo) joint friction the feed-forward compensates.
        parameters: gait timing and size.
        stand_pose: joint name -> standing angle [rad] for joints to fix by hand (the others
            are found by inverse kinematics).
    """

    def __init__(
        self,
        model: RobotModel,
        joint_names: Sequence[str],
        *,
        true_parameters: Mapping[str, float],
        total_mass: float,
        lower: FloatArray,
        upper: FloatArray,
        dt: float,
        friction: tuple[float, float, float],
        parameters: TrotParameters,
        stand_pose: Mapping[str, float] | None = None,
    ) -> None:
        parameters.validate()
        self.params = parameters
        self.names = tuple(joint_names)
        self.dt = dt
        self.mass = total_mass
        self.friction = friction
        limited = upper > lower
        self.lower = np.where(limited, lower + _LIMIT_MARGIN, -np.inf)
        self.upper = np.where(limited, upper - _LIMIT_MARGIN, np.inf)
        self.legs = [
            _Leg(model, limb.name, [self.names.index(j) for j in limb.joints],
                 model.foot_sphere(limb.name), true_parameters)
            for limb in model.limbs
        ]
        if len(self.legs) != 4:
            raise SimulationError(
                f"the trot needs a robot with 4 legs; this one has {len(self.legs)} limbs"
            )
        self.q_stand, self.height = self._standing(stand_pose or {})
        self._q_ref = self.q_stand.copy()
        self._q_prev: FloatArray | None = None
        self.kp, self.kd = self._gains()

    # ------------------------------------------------------------------ set-up
    def _seed(self) -> FloatArray:
        """Middle of each limited joint's range, 0 for unlimited joints."""
        limited = np.isfinite(self.lower) & np.isfinite(self.upper)
        mid = 0.5 * (np.where(limited, self.lower, 0.0) + np.where(limited, self.upper, 0.0))
        return np.asarray(mid)

    def _standing(self, fixed: Mapping[str, float]) -> tuple[FloatArray, float]:
        """Standing posture (J,) [rad] and base height [m]: feet below their neutral points."""
        up = np.array([0.0, 0.0, 1.0])
        zero = np.clip(np.zeros(len(self.names)), self.lower, self.upper)
        lengths = []
        for leg in self.legs:
            p, _ = leg.contact(zero[leg.columns], up)
            leg.nominal = p.copy()
            lengths.append(-p[2])
        height = self.params.height_fraction * float(np.mean(lengths))
        q = self._seed()
        for name, value in fixed.items():
            q[self.names.index(name)] = value
        free = np.array([n not in fixed for n in self.names])
        for leg in self.legs:
            leg.nominal[2] = -height
            cols = np.array(leg.columns)
            for _ in range(100):
                q[cols] = self._ik_step(leg, q[cols], leg.nominal, up, q[cols], free[cols])
            p, _ = leg.contact(q[cols], up)
            if np.linalg.norm(p - leg.nominal) > 1e-4:
                raise SimulationError(
                    f"no standing posture for leg {leg.name}: the foot stays "
                    f"{1e3 * np.linalg.norm(p - leg.nominal):.0f} mm from {leg.nominal.round(3)} "
                    "m; pass --stand-pose or a smaller --stand-height"
                )
            x, y = leg.nominal[0], leg.nominal[1]
            leg.phase_offset = 0.0 if x * y > 0 else 0.5
        return q, height

    def _gains(self) -> tuple[FloatArray, FloatArray]:
        """Joint PD gains: stiffness for the stance load, damping bounded by the step."""
        w = 2.0 * np.pi * self.params.bandwidth_hz
        up = np.array([0.0, 0.0, 1.0])
        kp = np.zeros(len(self.names))
        kd = np.zeros(len(self.names))
        share = self.mass / 2.0  # two stance legs carry the robot
        for leg in self.legs:
            q = self.q_stand[leg.columns]
            _, jac = leg.contact(q, up)
            # Effective inertia of the body share seen by each joint: m |∂p/∂q_j|².
            inertia = share * np.sum(jac**2, axis=0) + 1e-3
            kp[leg.columns] = inertia * w * w
            kd[leg.columns] = inertia * 2.0 * w
        return kp, kd

    def limit_gains(self, mass_matrix: FloatArray) -> None:
        """Bound the gains by the stability of semi-implicit Euler.

        Explicit joint stiffness and damping are stable when the eigenvalues of dt²·M⁻¹K_p and
        dt·M⁻¹K_d stay below 2 (and 4); M⁻¹ is taken with the base free and the feet in the
        air (the smallest effective inertias). The largest contributors are lowered until both
        spectral radii are at most 1.

        Args:
            mass_matrix: (6 + J, 6 + J) floating-base mass matrix at the standing pose (base
                coordinates first) [kg, kg·m, kg·m²].
        """
        inverse = np.asarray(np.linalg.inv(mass_matrix)[6:, 6:], dtype=np.float64)
        sqrt_inv = _sqrtm(inverse)
        for gains, scale in ((self.kd, self.dt), (self.kp, self.dt**2)):
            for _ in range(500):
                scaled = scale * sqrt_inv @ np.diag(gains) @ sqrt_inv
                if float(np.max(np.linalg.eigvalsh(scaled))) <= _STABILITY_MARGIN:
                    break
                worst = int(np.argmax(gains * np.diag(inverse)))
                gains[worst] *= 0.9

    # ------------------------------------------------------------------ kinematics
    def _ik_step(
        self, leg: _Leg, q: FloatArray, target: FloatArray, up: FloatArray,
        posture: FloatArray, free: FloatArray | None = None,
    ) -> FloatArray:
        p, jac = leg.contact(q, up)
        if free is not None:
            jac = jac * free[None, :]
        error = target - p
        jjt = jac @ jac.T + _IK_DAMPING**2 * np.eye(3)
        step = jac.T @ np.linalg.solve(jjt, error)
        pinv = jac.T @ np.linalg.inv(jjt)
        null = np.eye(leg.n) - pinv @ jac
        step += 0.1 * null @ (posture - q)
        if free is not None:
            step = step * free
        lo, hi = self.lower[leg.columns], self.upper[leg.columns]
        return np.asarray(np.clip(q + step, lo, hi))

    # ------------------------------------------------------------------ gait
    def _gait(self, t: float) -> tuple[float, float]:
        """(gait amplitude in [0, 1], phase clock [cycles]) at time t [s]."""
        p = self.params
        moving = t - p.stand_s
        if moving <= 0.0:
            return 0.0, 0.0
        ramp = 1.0 if moving >= p.ramp_s or p.ramp_s == 0 else 0.5 * (
            1.0 - np.cos(np.pi * moving / p.ramp_s))
        return float(ramp), moving / p.period_s

    def _foot_target(
        self, leg: _Leg, amplitude: float, clock: float, velocity_error: FloatArray
    ) -> tuple[FloatArray, float]:
        """Heading-frame contact point target (3,) and the leg's load weight in [0, 1]."""
        p = self.params
        target = leg.nominal.copy()
        if amplitude == 0.0:
            return target, 1.0
        phase = (clock + leg.phase_offset) % 1.0
        step = amplitude * p.speed_m_s * p.period_s * p.duty  # stance stroke [m]
        if phase < p.duty:
            s = phase / p.duty
            target[0] += step * (0.5 - s)
            blend = _WEIGHT_BLEND
            weight = min(1.0, s / blend, (1.0 - s) / blend)
            weight = max(weight, 1.0 - amplitude)
        else:
            s = (phase - p.duty) / (1.0 - p.duty)
            travel = s - np.sin(2.0 * np.pi * s) / (2.0 * np.pi)
            landing = 0.5 * step + p.raibert_gain * velocity_error[:2]
            start = np.array([-0.5 * step, 0.0])
            target[:2] += start + (landing - start) * travel
            target[2] += amplitude * p.step_height_m * 0.5 * (1.0 - np.cos(2.0 * np.pi * s))
            weight = 1.0 - amplitude
        return target, float(weight)

    # ------------------------------------------------------------------ control
    def torque(
        self,
        t: float,
        q: FloatArray,
        dq: FloatArray,
        world_from_base: FloatArray,
        base_velocity: FloatArray,
    ) -> FloatArray:
        """Motor torques (J,) [N·m] at time t [s].

        Args:
            q, dq: (J,) joint positions [rad] and velocities [rad/s].
            world_from_base: (3, 3) the base's orientation.
            base_velocity: (3,) the base link origin's velocity in the world [m/s].
        """
        yaw = np.arctan2(world_from_base[1, 0], world_from_base[0, 0])
        cy, sy = np.cos(yaw), np.sin(yaw)
        world_from_heading = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        up = world_from_base.T @ np.array([0.0, 0.0, 1.0])
        amplitude, clock = self._gait(t)
        v_heading = world_from_heading.T @ base_velocity
        velocity_error = v_heading - np.array([amplitude * self.params.speed_m_s, 0.0, 0.0])
        targets = []
        weights = []
        for leg in self.legs:
            target, weight = self._foot_target(leg, amplitude, clock, velocity_error)
            targets.append(target)
            weights.append(weight)
        total = max(sum(weights), 1e-9)
        q_des = self._q_ref.copy()
        tau = np.zeros(len(self.names))
        load = self.mass * GRAVITY * up
        for leg, target, weight in zip(self.legs, targets, weights, strict=True):
            cols = leg.columns
            q_leg = q_des[cols]
            for _ in range(_IK_ITERATIONS):
                q_leg = self._ik_step(leg, q_leg, target, up, self.q_stand[cols])
            q_des[cols] = q_leg
            _, jac = leg.contact(q[cols], up)
            tau[cols] = leg.gravity(q[cols], up) - jac.T @ (load * weight / total)
        dq_des = np.zeros_like(q_des) if self._q_prev is None else (q_des - self._q_prev) / self.dt
        self._q_prev = q_des
        self._q_ref = q_des
        fv, fc, fo = self.friction
        tau += fv * dq_des + fc * np.sign(dq_des) + fo
        tau += self.kp * (q_des - q) + self.kd * (dq_des - dq)
        return tau

    def describe(self) -> dict[str, Any]:
        """JSON-ready description of the controller."""
        return {
            "gait": "trot",
            "parameters": self.params.describe(),
            "law": "tau = kp (q_d - q) + kd (dq_d - dq) + G_leg(q) - J^T R^T F_d + "
            "friction(dq_d); q_d by damped least-squares IK of heading-frame foot targets",
            "standing_height_m": self.height,
            "q_stand": self.q_stand.tolist(),
            "pairs": {leg.name: leg.phase_offset for leg in self.legs},
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
        }


__all__ = ["TrotController", "TrotParameters", "parse_stand_pose"]
