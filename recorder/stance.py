"""A quadruped's legs from its kinematics: contact points, leg length, a standing pose by IK.

Everything here works in the base frame of a level robot and on pinocchio's free-flyer model of
the URDF (the base at the origin), so it applies to any leg with 3 or 4 joints:

- the **contact point** of a leg is the lowest point of its foot sphere
  (``RobotModel.foot_sphere``), ``center − radius·up``;
- the **leg length** L is the length of the chain from the leg's first joint to the contact
  point, the sum of its segments at the zero pose (the reach when every joint is straight);
- the **standing pose** puts every contact point straight below its hip (the first joint's
  origin, keeping the zero pose's lateral offset of the foot from it) at a common depth, the
  largest of ``height_fraction·L, …`` (down to ``0.4·L``) that damped least-squares inverse
  kinematics reaches inside the joint limits (a margin kept) from one of a few seeds.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from legid.errors import SimulationError
from legid.model import FootSphere, RobotModel
from recorder.foot_contact import FootContact

FloatArray = NDArray[np.float64]

LIMIT_MARGIN = 0.3  # [rad] standing pose to every joint limit (at most ¼ of the range): gait room
_IK_ITERATIONS = 200
_IK_DAMPING = 1e-3  # [m] damped least squares
_IK_TOLERANCE = 1e-4  # [m] a reached target
_HEIGHT_STEP = 0.05  # share of L by which the standing depth is lowered when IK fails
_MIN_HEIGHT_FRACTION = 0.4


@dataclass(frozen=True)
class LegGeometry:
    """One leg in the pinocchio free-flyer model.

    Attributes:
        name: limb name. joints: its joint names. v_index: (n,) their velocity indices.
        frame: pinocchio frame of the foot link.
        sphere_center: (3,) foot sphere centre in the foot frame [m]. radius: [m].
        hip: (3,) first joint origin in the base frame [m]. length: L [m].
        wheel_v: velocity index of the continuous joint that turns the contact sphere about its
            centre (a wheel, ``recorder.foot_contact``), or None.
    """

    name: str
    joints: tuple[str, ...]
    v_index: NDArray[np.intp]
    frame: int
    sphere_center: FloatArray
    radius: float
    hip: FloatArray
    length: float
    wheel_v: int | None = None


def free_flyer(model: RobotModel, gravity: float) -> pin.Model:
    """pinocchio's free-flyer model of the robot with gravity ``gravity`` [m/s²] along −z."""
    free = model.free_flyer_model()
    free.gravity = pin.Motion(np.array([0.0, 0.0, -gravity, 0.0, 0.0, 0.0]))
    return free


def contact_point(
    free: pin.Model, data: pin.Data, leg: LegGeometry
) -> tuple[FloatArray, FloatArray]:
    """(3,) world contact point and (3, nv) its Jacobian (world-aligned), after
    ``pin.computeJointJacobians`` and ``pin.updateFramePlacements``."""
    placement = data.oMf[leg.frame]
    arm = placement.rotation @ leg.sphere_center - np.array([0.0, 0.0, leg.radius])
    point = placement.translation + arm
    jac = pin.getFrameJacobian(free, data, leg.frame, pin.LOCAL_WORLD_ALIGNED)
    linear = jac[:3] - _skew(arm) @ jac[3:]
    return point, linear


def legs(
    model: RobotModel, free: pin.Model, contacts: Mapping[str, FootContact] | None = None
) -> list[LegGeometry]:
    """The geometry of every limb of ``model`` (in its order); ``contacts`` (limb name ->
    contact sphere, ``recorder.foot_contact``) replaces the foot's own collision sphere."""
    data = free.createData()
    pin.forwardKinematics(free, data, pin.neutral(free))
    pin.updateFramePlacements(free, data)
    out = []
    contacts = contacts or {}
    for limb in model.limbs:
        ids = [free.getJointId(j) for j in limb.joints]
        sphere = model.foot_sphere(limb.name)
        frame = model.body_frame(free, limb.foot)
        wheel_v = None
        given = contacts.get(limb.name)
        if given is not None:
            sphere = FootSphere(given.center, given.radius)
            frame = model.body_frame(free, given.link)
            if given.wheel is not None:
                wheel_v = int(free.joints[free.getJointId(given.wheel)].idx_v)
        origins = [np.array(data.oMi[i].translation) for i in ids]
        placement = data.oMf[frame]
        tip = placement.translation + placement.rotation @ sphere.center - [0, 0, sphere.radius]
        points = [*origins, np.asarray(tip)]
        segments = itertools.pairwise(points)
        length = float(sum(np.linalg.norm(b - a) for a, b in segments))
        out.append(LegGeometry(
            limb.name, limb.joints,
            np.array([free.joints[i].idx_v for i in ids]),
            frame, np.asarray(sphere.center, dtype=np.float64), float(sphere.radius),
            origins[0], length, wheel_v,
        ))
    return out


def _skew(v: FloatArray) -> FloatArray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class JointMap:
    """The simulator's joint angles (J,) <-> pinocchio configurations, for revolute and
    unbounded (continuous, nq = 2: cos, sin) joints alike.

    Args:
        free: the free-flyer model. names: (J,) joint names in the simulator's order.
    """

    def __init__(self, free: pin.Model, names: Sequence[str]) -> None:
        joints = [free.joints[free.getJointId(n)] for n in names]
        self.v_index = np.array([j.idx_v for j in joints])
        q_index = np.array([j.idx_q for j in joints])
        double = np.array([j.nq == 2 for j in joints])
        self._single = np.flatnonzero(~double)
        self._double = np.flatnonzero(double)
        self._q1 = q_index[~double]
        self._q2 = q_index[double]
        self._neutral = np.asarray(pin.neutral(free))
        self.column = {int(v): j for j, v in enumerate(self.v_index)}  # v index -> column

    def config(
        self, angles: FloatArray, position: FloatArray | None = None,
        world_from_base: FloatArray | None = None,
    ) -> FloatArray:
        """The configuration (nq,) of base pose (default: origin, level) and angles (J,)."""
        q = self._neutral.copy()
        if position is not None:
            q[:3] = position
        if world_from_base is not None:
            q[3:7] = pin.Quaternion(world_from_base).coeffs()
        q[self._q1] = angles[self._single]
        a = angles[self._double]
        q[self._q2] = np.cos(a)
        q[self._q2 + 1] = np.sin(a)
        return q


def _solve(
    free: pin.Model, joints: JointMap, leg: LegGeometry, angles: FloatArray,
    target: FloatArray, lower: FloatArray, upper: FloatArray, free_cols: FloatArray,
) -> tuple[FloatArray, float]:
    """DLS IK of one leg (base at the origin); returns the angles (J,) and the error [m]."""
    data = free.createData()
    angles = angles.copy()
    cols = np.array([joints.column[int(v)] for v in leg.v_index])
    error = np.inf
    for _ in range(_IK_ITERATIONS):
        q = joints.config(angles)
        pin.computeJointJacobians(free, data, q)
        pin.updateFramePlacements(free, data)
        point, jac = contact_point(free, data, leg)
        diff = target - point
        error = float(np.linalg.norm(diff))
        if error < _IK_TOLERANCE:
            break
        j = jac[:, leg.v_index] * free_cols[cols][None, :]
        step = j.T @ np.linalg.solve(j @ j.T + _IK_DAMPING**2 * np.eye(3), diff)
        step *= min(1.0, 0.3 / max(float(np.abs(step).max()), 1e-12))  # at most 0.3 rad
        angles[cols] = np.clip(angles[cols] + step, lower[cols], upper[cols])
    return angles, error


def standing_pose(
    free: pin.Model,
    leg_list: Sequence[LegGeometry],
    joints: JointMap,
    names: Sequence[str],
    lower: FloatArray,
    upper: FloatArray,
    height_fraction: float,
    fixed: Mapping[str, float] | None = None,
) -> tuple[FloatArray, float, list[FloatArray]]:
    """The standing pose.

    Args:
        free, leg_list, joints: the free-flyer model, :func:`legs` and the joint map.
        names: (J,) the simulator's joint order. lower, upper: (J,) limits [rad]
            (upper ≤ lower: unlimited).
        height_fraction: the first standing depth to try, as a share of the mean leg length.
        fixed: joint name -> angle [rad] for joints the user fixes (``stand_pose``).

    Returns:
        (J,) joint angles [rad], the base link height above the ground [m] and each leg's
        (3,) contact point in the base frame [m].

    Raises:
        SimulationError: no depth down to 0.4 L is reachable inside the limits.
    """
    limited = upper > lower
    margin = np.minimum(LIMIT_MARGIN, 0.25 * np.abs(upper - lower))
    lo = np.where(limited, lower + margin, -np.inf)
    hi = np.where(limited, upper - margin, np.inf)
    fixed = fixed or {}
    free_cols = np.array([0.0 if n in fixed else 1.0 for n in names])
    for leg in leg_list:  # a wheel turning moves no contact: it stays at its angle
        if leg.wheel_v is not None:
            free_cols[joints.column[leg.wheel_v]] = 0.0
    base = np.array([fixed.get(n, 0.0) for n in names])
    length = float(np.mean([leg.length for leg in leg_list]))
    data = free.createData()
    pin.forwardKinematics(free, data, joints.config(np.zeros(len(names))))
    pin.updateFramePlacements(free, data)
    neutral_tip = [contact_point(free, data, leg)[0] for leg in leg_list]
    fraction = height_fraction
    while fraction >= _MIN_HEIGHT_FRACTION - 1e-9:
        depth = fraction * length
        angles = base.copy()
        targets = []
        for leg, tip in zip(leg_list, neutral_tip, strict=True):
            target = np.array([leg.hip[0], tip[1], -depth])
            cols = np.array([joints.column[int(v)] for v in leg.v_index])
            best: tuple[FloatArray, float] | None = None
            for seed in _seeds(lo[cols], hi[cols]):
                start = angles.copy()
                start[cols] = np.where(free_cols[cols] > 0, seed, base[cols])
                solved, error = _solve(free, joints, leg, start, target, lo, hi, free_cols)
                if best is None or error < best[1]:
                    best = (solved, error)
                if error < _IK_TOLERANCE:
                    break
            assert best is not None
            if best[1] >= 10 * _IK_TOLERANCE:
                break
            angles[cols] = best[0][cols]
            targets.append(target)
        else:
            return angles, depth, targets
        fraction -= _HEIGHT_STEP
    raise SimulationError(
        f"no standing pose: the feet reach no depth between {height_fraction:.2f} and "
        f"{_MIN_HEIGHT_FRACTION} of the leg length ({length:.3f} m) below the hips inside the "
        "joint limits; pass `stand_pose`"
    )


def _seeds(lo: FloatArray, hi: FloatArray) -> list[FloatArray]:
    """IK starting points: the middle of the ranges, then bent knees either way."""
    lo_ok, hi_ok = np.isfinite(lo), np.isfinite(hi)
    low, high = np.where(lo_ok, lo, 0.0), np.where(hi_ok, hi, 0.0)
    mid = np.where(lo_ok & hi_ok, 0.5 * (low + high), 0.0)
    mid = np.where(lo_ok & ~hi_ok, low + 0.5, mid)
    mid = np.where(~lo_ok & hi_ok, high - 0.5, mid)
    seeds = [mid]
    for sign in (1.0, -1.0):
        bent = np.zeros_like(mid)
        bent[1:] = sign * np.array([0.6, -1.2, 0.6][: len(mid) - 1])
        seeds.append(np.clip(bent, lo, hi))
    return seeds


__all__ = ["JointMap", "LegGeometry", "contact_point", "free_flyer", "legs", "standing_pose"]
