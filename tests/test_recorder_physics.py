"""Physics closure of the recorder, checked with pinocchio directly (independent of legid.model).

Each limb's inverse dynamics, driven only by recorded data (joint position and velocity, IMU gyro
and specific force), plus the friction model, must reproduce the recorded joint torques: the
base enters as a free flyer with gravity 0, base velocity (0, ω) and base acceleration (f, ω̇)
moved from the IMU to the body origin (Galilean invariance, field notes). Accelerations are the
forward differences the semi-implicit Euler integrator implies: a_k = (v_{k+1} − v_k)/dt.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest

from legid.model import RobotModel
from legid.schema import STANDARD_GRAVITY
from recorder.scenarios import ScenarioConfig, SimulationResult, simulate

# [N·m] the bound; ideal data close to ~1e-9 (round-off of the difference quotients), so
# the bound has four orders of margin and still catches any wrong frame, sign or lever arm
# (those give errors of 1e-2..1 N·m).
CLOSURE_TOL = 1e-3
DURATION_S = 1.0  # [s] long enough for every joint to move (Table II period is 2 s)
G = STANDARD_GRAVITY  # [m/s²] the simulator's gravity


@functools.cache
def _result(scenario: str) -> SimulationResult:
    return simulate(ScenarioConfig(scenario=scenario, duration_s=DURATION_S))


def closure_error(result: SimulationResult) -> np.ndarray:
    """(N−1, J) |recorded effort − rebuilt torque| [N·m]."""
    model = pin.buildModelFromXML(result.urdf, pin.JointModelFreeFlyer())
    model.gravity.linear[:] = 0.0
    data = model.createData()
    imu_frame = model.getFrameId(result.imu.frame_id)
    base_from_imu = model.frames[imu_frame].placement  # the IMU is fixed to the root body
    rot_bi, r = base_from_imu.rotation, base_from_imu.translation
    joints = result.joints
    dt = (joints.t_ns[1] - joints.t_ns[0]) * 1e-9
    assert joints.velocity is not None and joints.effort is not None
    ddq = np.diff(joints.velocity, axis=0) / dt
    omega = result.imu.angular_velocity @ rot_bi.T  # (N, 3) in the body frame
    omega_dot = np.diff(omega, axis=0) / dt
    f_body = result.imu.linear_acceleration @ rot_bi.T
    columns = [model.joints[model.getJointId(name)].idx_q for name in joints.names]
    # Continuous joints (e.g. wheels) have q = (cos θ, sin θ) in pinocchio.
    unbounded = [model.joints[model.getJointId(name)].nq == 2 for name in joints.names]
    vcols = [model.joints[model.getJointId(name)].idx_v for name in joints.names]
    # the friction the recorder applied, from the log's truth (scaled to the robot's size)
    fv = np.array([result.parameters[f"{name}.fv"] for name in joints.names])
    fc = np.array([result.parameters[f"{name}.fc"] for name in joints.names])
    errors = np.empty((ddq.shape[0], len(joints.names)))
    for k in range(ddq.shape[0]):
        q = pin.neutral(model)
        for col, angle, two in zip(columns, joints.position[k], unbounded, strict=True):
            q[col : col + 2 if two else col + 1] = (np.cos(angle), np.sin(angle)) if two else angle
        v = np.zeros(model.nv)
        v[3:6] = omega[k]
        v[vcols] = joints.velocity[k]
        a = np.zeros(model.nv)
        w, wd = omega[k], omega_dot[k]
        a[0:3] = f_body[k] - np.cross(wd, r) - np.cross(w, np.cross(w, r))
        a[3:6] = wd
        a[vcols] = ddq[k]
        tau = pin.rnea(model, data, q, v, a)[vcols]
        tau += fv * joints.velocity[k] + fc * np.sign(joints.velocity[k])
        errors[k] = np.abs(joints.effort[k] - tau)
    return errors


@pytest.mark.parametrize("scenario", ["hang", "shake"])
def test_limb_inverse_dynamics_from_recorded_data_reproduce_recorded_torques(scenario: str) -> None:
    errors = closure_error(_result(scenario))
    assert np.median(errors) < CLOSURE_TOL
    # Every joint, not only on average: a wrong limb would hide in a global median.
    assert np.all(np.median(errors, axis=0) < CLOSURE_TOL)


def test_trot_swing_legs_close_without_contact_forces() -> None:
    """A trotting limb whose contact truth is zero obeys its free-limb equations exactly.

    Sample k's contact is the ground's wrench during step k → k + 1, so a zero wrench must mean
    no external force on the limb: its torques close with the IMU alone, however the other feet
    shake the body. Stance samples (ground force on the limb) must not close: the check can fail.
    """
    result = simulate(ScenarioConfig(scenario="trot", profile="ideal", duration_s=2.5))
    errors = closure_error(result)
    names = list(result.joints.names)
    for limb in RobotModel.from_urdf(result.urdf).limbs:
        cols = [names.index(j) for j in limb.joints]
        loaded = np.abs(result.contacts[limb.foot].force[: errors.shape[0]]).sum(axis=1) > 0
        swing = errors[~loaded][:, cols]
        assert swing.shape[0] > 200, limb.name  # it walks: a few swing phases in 1.5 s
        assert np.all(swing < CLOSURE_TOL), (limb.name, swing.max())
        assert np.median(errors[loaded][:, cols]) > 10 * CLOSURE_TOL


def test_closure_fails_without_the_imu_lever_arm() -> None:
    """The check can fail: ignoring the body's rotation in shake breaks the closure."""
    result = _result("shake")
    spoiled = SimulationResult(
        **{**result.__dict__, "imu": type(result.imu)(
            result.imu.t_ns, result.imu.frame_id, result.imu.orientation_xyzw,
            np.zeros_like(result.imu.angular_velocity), result.imu.linear_acceleration,
        )}
    )
    assert np.median(closure_error(spoiled)) > 10 * CLOSURE_TOL


def test_imu_reads_plus_g_up_at_rest() -> None:
    result = _result("hang")
    expected = np.array([0.0, 0.0, G])  # body up = IMU z (the IMU is not rotated in paper16)
    np.testing.assert_allclose(result.specific_force, np.tile(expected, (len(result.q), 1)),
                               atol=1e-9)
    np.testing.assert_allclose(result.omega, 0.0, atol=1e-12)
