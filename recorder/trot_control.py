"""Whole-body trot controller on joint torques, for any quadruped with 3 or 4 joints per leg.

One control step (every second simulation step, 500 Hz at 1 kHz, as a robot's whole-body
controller runs; the friction feed-forward every step), on pinocchio's free-flyer model:

1. **Gait** (``recorder.gait``): diagonal pairs, each leg in stance for ``duty`` of the cycle;
   a stance leg's load weight rises and falls smoothly around touchdown and lift-off.
2. **Body wrench.** A PD on the centre of mass (height, lateral position, forward speed) and on
   the base attitude (level, initial heading) gives the wrench the ground must apply:
   ``F = m (g + Kp e_c + Kd ė_c)``, ``T = I_G (Kp_R e_R − Kd_R ω)`` (I_G the centroidal inertia).
3. **Force distribution.** The stance feet share (F, T) by weighted least squares
   (``min Σ |F_i|² / w_i`` subject to the wrench, regularized), each force then clipped to
   unilateral contact and a friction pyramid inside the ground's friction.
4. **Leg torques.** Stance: ``τ = h − Jᵀ F_i`` (h: pinocchio's gravity and Coriolis terms of
   the leg's joints). Swing: ``τ = h + Jᵀ Λ (ω² e_p + 2 ω ė_p)`` towards a cycloid from lift-off
   to a Raibert touchdown point under the hip (Λ the foot's operational-space mass). Legs with
   a redundant joint also get a joint PD towards the standing pose in the Jacobian's null space.
   Friction feed-forward ``fv q̇ + fc sgn(q̇) + fo`` cancels the simulated joint friction.

The controller reads the simulator's true base state (a robot would use its state estimator);
the log carries only the sensors.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from legid.errors import SimulationError
from legid.model import RobotModel
from recorder import stance
from recorder.foot_contact import FootContact
from recorder.gait import GaitSchedule, TrotParameters, derive_gait
from recorder.sim import GRAVITY

FloatArray = NDArray[np.float64]

BODY_HEIGHT_HZ = 2.0  # [Hz] centre-of-mass height and lateral PD bandwidth
BODY_SPEED_HZ = 1.0  # [Hz] forward position/speed PD bandwidth
ATTITUDE_HZ = 2.5  # [Hz] roll/pitch/yaw PD bandwidth
SWING_HZ = 8.0  # [Hz] swing foot PD bandwidth
POSTURE_HZ = 4.0  # [Hz] null-space joint PD of redundant legs
CONTROL_DIVIDER = 2  # the law runs every 2nd step (500 Hz at 1 kHz), held in between
FRICTION_SHARE = 0.7  # foot forces stay inside this share of the friction coefficient
_REGULARIZATION = 1e-6  # relative regularization of the force distribution


class TrotController:
    """Trot on joint torques (see the module docstring).

    Args:
        model: the robot (limbs, feet). joint_names: (J,) simulator joint order.
        total_mass: [kg]. lower, upper: (J,) joint limits [rad].
        dt: control period [s]. friction: (fv, fc, fo) simulated joint friction.
        parameters: gait overrides (None fields are derived from the legs).
        stand_pose: joint name -> standing angle [rad] fixed by the user.
        contacts: limb name -> contact sphere of a foot without a collision sphere (a wheel,
            a mesh; ``recorder.foot_contact``).
    """

    def __init__(
        self,
        model: RobotModel,
        joint_names: Sequence[str],
        *,
        total_mass: float,
        lower: FloatArray,
        upper: FloatArray,
        dt: float,
        friction: tuple[float, float, float],
        parameters: TrotParameters,
        stand_pose: Mapping[str, float] | None = None,
        contacts: Mapping[str, FootContact] | None = None,
    ) -> None:
        parameters.validate()
        if len(model.limbs) != 4:
            raise SimulationError(
                f"the trot needs a robot with 4 legs; this one has {len(model.limbs)} limbs"
            )
        bad = [limb.name for limb in model.limbs if len(limb.joints) not in (3, 4)]
        if bad:
            raise SimulationError(
                f"the trot needs 3 or 4 joints per leg; legs {bad} have "
                f"{[len(model.limb(b).joints) for b in bad]}"
            )
        self.names = tuple(joint_names)
        self.dt = dt
        self.mass = total_mass
        self.friction = friction
        self.free = stance.free_flyer(model, GRAVITY)
        self.data = self.free.createData()
        self.legs = stance.legs(model, self.free, contacts)
        length = float(np.mean([leg.length for leg in self.legs]))
        self.params = derive_gait(parameters, length)
        self.speed = float(self.params.speed_m_s or 0.0)  # [m/s]
        self.step_height = float(self.params.step_height_m or 0.0)  # [m]
        self.joints = stance.JointMap(self.free, self.names)
        self.q_stand, self.height, feet = stance.standing_pose(
            self.free, self.legs, self.joints, self.names, lower, upper,
            self.params.height_fraction, stand_pose,
        )
        self.nominal = np.array([[f[0], f[1]] for f in feet])  # (4, 2) in the heading frame
        self.schedule = GaitSchedule(self.params, [f[0] * f[1] > 0 for f in feet])
        self._vi = self.joints.v_index
        self._sim_col = self.joints.column
        self._eye3, self._eye6 = np.eye(3), np.eye(6)
        self._gravity = np.array([0.0, 0.0, GRAVITY])
        self._cols = [np.array([self._sim_col[int(v)] for v in leg.v_index]) for leg in self.legs]
        # a wheel's column of the leg Jacobian (its turning rolls the contact point): zeroed in
        # swing, where the wheel is held and the leg moves the wheel's centre
        self._wheel = [None if leg.wheel_v is None else int(np.flatnonzero(
            leg.v_index == leg.wheel_v)[0]) for leg in self.legs]
        self._setup_gains()
        # contiguous index sets as slices (views, no copies in the control loop)
        self._col_index = [_as_slice(c) for c in self._cols]
        self._v_index = [_as_slice(leg.v_index) for leg in self.legs]
        self._start: FloatArray | None = None
        self._held: FloatArray | None = None
        self._step = 0
        self._liftoff = np.zeros((4, 3))
        self._was_swing = np.zeros(4, dtype=bool)
        self._prev_target = np.zeros((4, 3))

    # ------------------------------------------------------------------ set-up
    def _setup_gains(self) -> None:
        """Swing-foot operational-space masses, centroidal inertia, posture gains at standing."""
        qp = self.joints.config(self.q_stand, np.array([0.0, 0.0, self.height]))
        m = pin.crba(self.free, self.data, qp)
        m = np.triu(m) + np.triu(m, 1).T
        pin.computeJointJacobians(self.free, self.data, qp)
        pin.updateFramePlacements(self.free, self.data)
        pin.ccrba(self.free, self.data, qp, np.zeros(self.free.nv))
        self.inertia = np.array(self.data.Ig.inertia)
        self.lam = []
        self.posture_kp = np.zeros(len(self.names))
        self.posture_kd = np.zeros(len(self.names))
        w = 2.0 * np.pi * POSTURE_HZ
        for leg, wheel in zip(self.legs, self._wheel, strict=True):
            block = m[np.ix_(leg.v_index, leg.v_index)]
            _, jac = stance.contact_point(self.free, self.data, leg)
            j = jac[:, leg.v_index]
            if wheel is not None:
                j[:, wheel] = 0.0
            self.lam.append(np.linalg.inv(j @ np.linalg.pinv(block) @ j.T + 1e-9 * np.eye(3)))
            cols = [self._sim_col[int(v)] for v in leg.v_index]
            diag = np.diag(block)
            self.posture_kp[cols] = diag * w * w
            self.posture_kd[cols] = diag * 2.0 * w

    # ------------------------------------------------------------------ control
    def due(self) -> bool:
        """True when the next :meth:`torque` call updates the law (it needs the base state);
        otherwise :meth:`hold` gives the same torque without it."""
        return self._held is None or self._step % CONTROL_DIVIDER == 0

    def hold(self, dq: FloatArray) -> FloatArray:
        """Motor torques (J,) [N·m] of a step between two updates: the held law plus the
        friction feed-forward at the joint velocities ``dq`` (J,) [rad/s]."""
        if self._held is None:
            raise SimulationError("the trot controller holds a torque before its first update")
        self._step += 1
        return self._held + self._friction(dq)

    def torque(
        self,
        t: float,
        q: FloatArray,
        dq: FloatArray,
        position: FloatArray,
        world_from_base: FloatArray,
        velocity: FloatArray,
        omega: FloatArray,
    ) -> FloatArray:
        """Motor torques (J,) [N·m] at time t [s]: the whole-body law, updated every
        ``CONTROL_DIVIDER`` steps and held in between, plus the friction feed-forward of every
        step.

        Args:
            q, dq: (J,) joint positions [rad] and velocities [rad/s].
            position, world_from_base: the base link's pose in the world [m].
            velocity, omega: (3,) its origin's linear [m/s] and angular [rad/s] velocity in the
                world.
        """
        if not self.due():
            return self.hold(dq)
        self._step += 1
        self._held = self._control(t, q, dq, position, world_from_base, velocity, omega)
        return self._held + self._friction(dq)

    def _friction(self, dq: FloatArray) -> FloatArray:
        fv, fc, fo = self.friction
        return fv * dq + fc * np.sign(dq) + fo

    def _control(
        self, t: float, q: FloatArray, dq: FloatArray, position: FloatArray,
        world_from_base: FloatArray, velocity: FloatArray, omega: FloatArray,
    ) -> FloatArray:
        """The whole-body law without the friction feed-forward (see :meth:`torque`)."""
        free, data = self.free, self.data
        qp = self.joints.config(q, position, world_from_base)
        vp = np.empty(free.nv)
        vp[:3] = world_from_base.T @ velocity
        vp[3:6] = world_from_base.T @ omega
        vp[self._vi] = dq
        pin.computeJointJacobians(free, data, qp)
        pin.updateFramePlacements(free, data)
        points, jacs = self._contacts()
        h = pin.nonLinearEffects(free, data, qp, vp)
        com = pin.centerOfMass(free, data, qp, vp)
        vcom = np.array(data.vcom[0])
        if self._start is None:
            self._start = self._begin(com, world_from_base)
        start = self._start
        amplitude, distance, phases = self.schedule.state(t)
        p = self.params
        heading = self._heading
        v_cmd = amplitude * self.speed * heading
        c_des = start + distance * heading
        c_des[2] = start[2]
        # body wrench
        force = self.mass * (self._gravity + self._gains_p @ (c_des - com)
                             + self._gains_d @ (v_cmd - vcom))
        wr = 2.0 * np.pi * ATTITUDE_HZ
        e_r = pin.log3(self._r_des @ world_from_base.T)
        moment = self.inertia @ (wr * wr * e_r - 2.0 * wr * omega)
        weights = [self.schedule.load(ph, amplitude) for ph in phases]
        forces = self._distribute(force, moment, com, points, weights)
        tau = np.zeros(len(self.names))
        yaw = np.arctan2(world_from_base[1, 0], world_from_base[0, 0])
        rot_yaw = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        w_sw = 2.0 * np.pi * SWING_HZ
        pull = (self.posture_kp * (self.q_stand - q) - self.posture_kd * dq).tolist()
        for i in range(len(self.legs)):
            cols, vi = self._col_index[i], self._v_index[i]
            jl = jacs[i][:, vi]
            swing, s = self.schedule.swing(phases[i], amplitude)
            wheel = self._wheel[i]
            if swing and wheel is not None:
                jl = jl.copy()
                jl[:, wheel] = 0.0
            if swing:
                if not self._was_swing[i]:
                    self._liftoff[i] = points[i]
                    self._prev_target[i] = points[i]
                hip = position[:2] + rot_yaw @ self.nominal[i]
                landing = (hip + 0.5 * p.stance_s * vcom[:2]
                           + p.raibert_gain * (vcom[:2] - v_cmd[:2]))
                target = self._swing_target(self._liftoff[i], landing, s, amplitude)
                v_target = (target - self._prev_target[i]) / (self.dt * CONTROL_DIVIDER)
                self._prev_target[i] = target
                v_foot = jacs[i] @ vp
                if wheel is not None:
                    v_foot -= jacs[i][:, self.legs[i].wheel_v] * vp[self.legs[i].wheel_v]
                cmd = self.lam[i] @ (w_sw * w_sw * (target - points[i])
                                     + 2.0 * w_sw * (v_target - v_foot))
                tau[cols] = h[vi] + jl.T @ cmd
            else:
                tau[cols] = h[vi] - jl.T @ forces[i]
            self._was_swing[i] = swing
            if len(self._cols[i]) > 3:
                tau[cols] += self._posture(jl, [pull[c] for c in self._cols[i]])
        return tau

    @staticmethod
    def _posture(jl: FloatArray, pull: Sequence[float]) -> FloatArray:
        """(4,) null-space part of the posture torques ``pull`` (4,) [N·m] of a 4-joint leg
        with (3, 4) Jacobian ``jl``.

        The null space is 1-D: I − J⁺J = n nᵀ / |n|², n the signed 3×3 minors of J (the
        generalized cross product of its rows), here in plain floats.
        """
        (a0, a1, a2, a3), (b0, b1, b2, b3), (c0, c1, c2, c3) = jl.tolist()
        n = (a1 * (b2 * c3 - b3 * c2) - a2 * (b1 * c3 - b3 * c1) + a3 * (b1 * c2 - b2 * c1),
             -(a0 * (b2 * c3 - b3 * c2) - a2 * (b0 * c3 - b3 * c0) + a3 * (b0 * c2 - b2 * c0)),
             a0 * (b1 * c3 - b3 * c1) - a1 * (b0 * c3 - b3 * c0) + a3 * (b0 * c1 - b1 * c0),
             -(a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)))
        scale = sum(x * y for x, y in zip(n, pull, strict=True)) / sum(x * x for x in n)
        return np.array([x * scale for x in n])

    def _contacts(self) -> tuple[list[FloatArray], list[FloatArray]]:
        """Every leg's (3,) contact point and (3, nv) its Jacobian (``stance.contact_point``),
        after the kinematics of :meth:`_control`."""
        free, data = self.free, self.data
        points, jacs = [], []
        for leg in self.legs:
            placement = data.oMf[leg.frame]
            arm = placement.rotation @ leg.sphere_center
            arm[2] -= leg.radius
            points.append(placement.translation + arm)
            jac = pin.getFrameJacobian(free, data, leg.frame, pin.LOCAL_WORLD_ALIGNED)
            jacs.append(jac[:3] - stance._skew(arm) @ jac[3:])
        return points, jacs

    def _begin(self, com: FloatArray, world_from_base: FloatArray) -> FloatArray:
        """Fix the heading and the body gains at the first step; return the start point."""
        yaw = float(np.arctan2(world_from_base[1, 0], world_from_base[0, 0]))
        cy, sy = np.cos(yaw), np.sin(yaw)
        self._heading = np.array([cy, sy, 0.0])
        lateral = np.array([-sy, cy, 0.0])
        self._r_des = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        wz, wx = 2.0 * np.pi * BODY_HEIGHT_HZ, 2.0 * np.pi * BODY_SPEED_HZ
        along = np.outer(self._heading, self._heading)
        across = np.outer(lateral, lateral) + np.diag([0.0, 0.0, 1.0])
        self._gains_p = wx * wx * along + wz * wz * across
        self._gains_d = 2.0 * wx * along + 2.0 * wz * across
        return np.array(com, dtype=np.float64)

    def _swing_target(
        self, start: FloatArray, landing: FloatArray, s: float, amplitude: float
    ) -> FloatArray:
        travel = s - np.sin(2.0 * np.pi * s) / (2.0 * np.pi)
        out = np.empty(3)
        out[:2] = start[:2] + (landing - start[:2]) * travel
        lift = amplitude * self.step_height * 0.5 * (1.0 - np.cos(2.0 * np.pi * s))
        out[2] = start[2] * (1.0 - travel) + lift
        return out

    def _distribute(
        self, force: FloatArray, moment: FloatArray, com: FloatArray,
        points: list[FloatArray], weights: Sequence[float],
    ) -> list[FloatArray]:
        """Per-foot ground forces (3,) [N] sharing the wrench among the loaded feet.

        With A_k = [I; [r_k]×] (r_k the foot from the centre of mass), the forces
        F_k = w_k A_kᵀ λ solve Σ A_k F_k = (force, moment) with the Gram matrix
        Σ w_k A_k A_kᵀ = [[Σw I, −[Σ w r]×], [[Σ w r]×, Σ w (|r|² I − r rᵀ)]] (regularized).
        """
        out = [np.zeros(3) for _ in points]
        active = [i for i, w in enumerate(weights) if w > 1e-6]
        if not active:
            return out
        # plain floats: a 6×6 system assembled from four feet, numpy's per-call cost dominates
        arms = [(i, weights[i], *(points[i] - com).tolist()) for i in active]
        sw = sx = sy = sz = s2 = mxx = mxy = mxz = myy = myz = mzz = 0.0
        for _, w, x, y, z in arms:
            sw += w
            sx, sy, sz = sx + w * x, sy + w * y, sz + w * z
            s2 += w * (x * x + y * y + z * z)
            mxx, mxy, mxz = mxx + w * x * x, mxy + w * x * y, mxz + w * x * z
            myy, myz, mzz = myy + w * y * y, myz + w * y * z, mzz + w * z * z
        reg = _REGULARIZATION * (3.0 * sw + 2.0 * s2)
        gram = np.array([
            [sw + reg, 0.0, 0.0, 0.0, sz, -sy],
            [0.0, sw + reg, 0.0, -sz, 0.0, sx],
            [0.0, 0.0, sw + reg, sy, -sx, 0.0],
            [0.0, -sz, sy, s2 - mxx + reg, -mxy, -mxz],
            [sz, 0.0, -sx, -mxy, s2 - myy + reg, -myz],
            [-sy, sx, 0.0, -mxz, -myz, s2 - mzz + reg],
        ])
        lam = np.linalg.solve(gram, np.concatenate([force, moment])).tolist()
        lfx, lfy, lfz, lmx, lmy, lmz = lam
        mu = FRICTION_SHARE * self.params.foot_friction
        for i, w, x, y, z in arms:  # F = w (λ_F − r × λ_M), clipped to the friction pyramid
            fx = w * (lfx - (y * lmz - z * lmy))
            fy = w * (lfy - (z * lmx - x * lmz))
            fz = max(w * (lfz - (x * lmy - y * lmx)), 0.0)
            tangential = math.hypot(fx, fy)
            if tangential > mu * fz:
                fx, fy = fx * mu * fz / tangential, fy * mu * fz / tangential
            out[i] = np.array([fx, fy, fz])
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-ready description of the controller."""
        return {
            "gait": "trot",
            "parameters": self.params.describe(),
            "law": "stance: tau = h - J^T F_i (F_i: body PD wrench shared by weighted least "
            "squares, friction-clipped); swing: tau = h + J^T Lambda (w^2 e + 2 w de) to a "
            "cycloid; + friction feed-forward",
            "leg_length_m": float(np.mean([leg.length for leg in self.legs])),
            "standing_height_m": self.height,
            "q_stand": self.q_stand.tolist(),
            "pairs": {leg.name: self.schedule.offsets[i] for i, leg in enumerate(self.legs)},
        }


def _as_slice(index: NDArray[np.intp]) -> slice | NDArray[np.intp]:
    """A slice for consecutive indices (a view when indexing), else the indices."""
    start = int(index[0])
    if np.array_equal(index, np.arange(start, start + len(index))):
        return slice(start, start + len(index))
    return index


__all__ = ["TrotController"]
