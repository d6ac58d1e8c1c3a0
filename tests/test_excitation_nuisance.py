"""The design criterion with the accelerometer bias estimated (``legid.excitation.nuisance``):
the θ block of the augmented information, its gradient, and the predictions that use it.

The nuisance columns ∂τ/∂f come here from pinocchio's RNEA with the gravity changed (the body's
specific force f = Rᵀ(p̈ − g) acts as a gravity −R f), not from the code under test."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from legid.base_parameters import structural_base_parameters
from legid.excitation.design import LimbProblem
from legid.excitation.fourier import RestingFourier
from legid.excitation.limits import JointLimits
from legid.excitation.plan import hang
from legid.excitation.prediction import predict
from legid.excitation.reversals import ReversalPlan, reversal_start
from legid.model import RobotModel
from legid.regressors import LimbRegressor
from tests.smooth_motion import hang_case

PAPER16 = Path(str(resources.files("recorder") / "robots" / "paper16.urdf"))
GO1 = Path(__file__).resolve().parents[1] / ".." / "shared" / "external" / "unitree-urdfs" / \
    "go1.urdf"
ROBOTS = {"paper16": PAPER16, "go1": GO1}


def _problem(robot: str, criterion: str, *, estimate: bool, accel_bias_std: float = 0.0,
             mode: str | None = None) -> tuple[LimbProblem, np.ndarray]:
    path = ROBOTS[robot]
    if not path.is_file():
        pytest.skip(f"{path} is not available")
    model = RobotModel.from_urdf_file(path)
    name = model.limbs[0].name
    regressor = LimbRegressor(model, name)
    base = structural_base_parameters(regressor, moving_base=False, seed=1)
    limits = JointLimits.from_model(model, model.limb(name).joints, max_acceleration=5.0)
    fourier = RestingFourier(len(model.limb(name).joints), 3, 0.5)
    plan = ReversalPlan().for_period(2.0)
    problem = LimbProblem(regressor, base, limits, fourier, hang(model),
                          criterion=criterion,  # type: ignore[arg-type]
                          reversals=plan, accel_bias=accel_bias_std, samples=60,
                          bias_mode=mode or ("on" if estimate else "off"))  # type: ignore[arg-type]
    rng = np.random.default_rng(3)
    problem.set_directions(rng.choice([-1.0, 1.0], size=fourier.n_joints))
    reach = np.minimum(0.35 * 0.5 * (limits.upper - limits.lower), 0.6)
    x = reversal_start(fourier, limits.centre, reach, problem.directions, rng)
    return problem, x


def _rnea_force_columns(problem: LimbProblem, x: np.ndarray) -> np.ndarray:
    """(M, n, 3) ∂τ/∂f_k of the limb's joints from pinocchio's RNEA (v = a = 0, gravity −R e_k:
    τ is affine in the gravity, so this is the change per unit specific force)."""
    model = problem.regressor.model
    pm = model.pinocchio_model
    data = pm.createData()
    R = model.imu_rotation_in_base
    joints = problem.regressor.limb.joints
    q_limb = problem.fourier.linear_maps(problem.t)[0] @ x  # (M, n)
    ids = [pm.getJointId(j) for j in joints]
    idx_q = [pm.joints[i].idx_q for i in ids]
    idx_v = [pm.joints[i].idx_v for i in ids]
    rest = np.clip(0.0, pm.lowerPositionLimit, pm.upperPositionLimit)
    out = np.zeros((*q_limb.shape, 3))
    for k in range(3):
        pm.gravity = pin.Motion(np.concatenate([-R[:, k], np.zeros(3)]))
        for m, row in enumerate(q_limb):
            q = rest.copy()
            q[idx_q] = row
            tau = pin.rnea(pm, data, q, np.zeros(pm.nv), np.zeros(pm.nv))
            out[m, :, k] = tau[idx_v]
    return out


@pytest.mark.parametrize("robot", ["paper16", "go1"])
def test_schur_criterion_is_the_theta_block_of_the_augmented_inverse(robot: str) -> None:
    problem, x = _problem(robot, "d-optimal", estimate=True)
    Wb = problem.base.reduce(problem.rows(x))
    M, n, n_b = Wb.shape
    J = _rnea_force_columns(problem, x)
    Z = np.concatenate([Wb, -J], axis=-1).reshape(M * n, -1)
    theta_block = np.linalg.inv(Z.T @ Z)[:n_b, :n_b]
    _, log_det = np.linalg.slogdet(np.linalg.inv(theta_block) / M)
    assert problem.objective(x) == pytest.approx(-log_det, rel=1e-8, abs=1e-8)
    # the bias costs information: the criterion without it is lower (to minimise)
    plain, _ = _problem(robot, "d-optimal", estimate=False)
    assert plain.objective(x) < problem.objective(x) - 1e-3
    # the predicted standard errors: σ² (N / M) of that θ block
    N, sigma = 15000.0, 0.05
    p = predict(Wb, np.zeros(n_b), identification_samples=N, torque_noise=sigma, nuisance=J)
    expected = np.sqrt(np.diag(theta_block) * M / N) * sigma
    assert p.standard_errors == pytest.approx(expected, rel=1e-6)
    Wp = Z[:, :n_b] - Z[:, n_b:] @ np.linalg.lstsq(Z[:, n_b:], Z[:, :n_b], rcond=None)[0]
    s = np.linalg.svd(Wp, compute_uv=False)
    assert p.condition_number == pytest.approx(s[0] / s[-1], rel=1e-8)
    # the condition criterion is of the same θ block
    cond_problem, _ = _problem(robot, "condition", estimate=True)
    assert cond_problem.objective(x) == pytest.approx(np.log(s[0] / s[-1]), rel=1e-6)


@pytest.mark.parametrize("robot, criterion, mode, std", [
    ("paper16", "d-optimal", "on", 0.0), ("paper16", "condition", "on", 0.0),
    ("go1", "d-optimal", "on", 0.0), ("go1", "condition", "on", 0.0),
    ("paper16", "d-optimal", "off", 0.0098), ("go1", "d-optimal", "auto", 0.0098),
    ("go1", "condition", "auto", 0.0098),
])
def test_criterion_gradient_matches_finite_differences(robot: str, criterion: str,
                                                       mode: str, std: float) -> None:
    problem, x = _problem(robot, criterion, estimate=False, accel_bias_std=std, mode=mode)
    grad = problem.gradient(x)
    rng = np.random.default_rng(7)
    scale = np.maximum(np.abs(x), 1e-2)
    for _ in range(3):
        d = rng.standard_normal(x.size) * scale
        h = 1e-5
        numeric = (problem.objective(x + h * d) - problem.objective(x - h * d)) / (2 * h)
        assert grad @ d == pytest.approx(numeric, rel=2e-3, abs=1e-6 * np.abs(grad) @ np.abs(d))


def test_estimated_bias_leaves_the_sensor_prediction() -> None:
    """An accelerometer bias alone moves `direct` by A⁻¹bβ when it is not estimated, and not at
    all when it is (its columns are in the augmented rows); with the torque noise alone the
    estimated-bias sandwich is σ² of the augmented inverse's θ block (pinocchio's ∂τ/∂f)."""
    from legid.excitation.noise import SensorNoise, sensor_covariance

    model = RobotModel.from_urdf_file(PAPER16)
    case = hang_case(model)
    regressor, base, theta, motion, kept = (case.regressor, case.base, case.theta, case.motion,
                                            case.kept)
    t, q, dq, ddq = case.t, case.q, case.dq, case.ddq
    quiet = {"encoder_bits": 0, "gyro_density": 0.0, "accel_density": 0.0, "gyro_bias": 0.0}
    bias_only = SensorNoise(torque=0.0, accel_bias=0.0098, **quiet)  # type: ignore[arg-type]

    def se(noise: SensorNoise, mode: str) -> np.ndarray:
        cov = sensor_covariance(regressor, base, theta, q, dq, ddq, motion, kept, 1000.0,
                                noise, accel_bias=mode)  # type: ignore[arg-type]
        return np.sqrt(np.clip(np.diag(cov), 0.0, None))

    off, on = se(bias_only, "off"), se(bias_only, "on")
    assert np.median(off) > 1e-4
    # round-off of A⁻¹SA⁻¹ (cond(A) ~ 1e7) leaves ~1e-4 of the bias' effect, not more
    assert np.max(on / np.maximum(off, 1e-12)) < 1e-3
    torque_only = SensorNoise(torque=0.05, accel_bias=0.0, **quiet)  # type: ignore[arg-type]
    # ∂τ/∂f from pinocchio's RNEA (gravity −R e_k, v = a = 0) on the kept rows
    pm = model.pinocchio_model
    data = pm.createData()
    ids = [pm.getJointId(j) for j in regressor.limb.joints]
    idx_q = [pm.joints[i].idx_q for i in ids]
    idx_v = [pm.joints[i].idx_v for i in ids]
    rest = np.clip(0.0, pm.lowerPositionLimit, pm.upperPositionLimit)
    rows = np.flatnonzero(kept)[::10]
    J = np.zeros((rows.size, 4, 3))
    for k in range(3):
        pm.gravity = pin.Motion(np.concatenate([-model.imu_rotation_in_base[:, k], np.zeros(3)]))
        for m, i in enumerate(rows):
            x = rest.copy()
            x[idx_q] = q[i]
            J[m, :, k] = pin.rnea(pm, data, x, np.zeros(pm.nv), np.zeros(pm.nv))[idx_v]
    W = base.reduce(regressor.inverse_dynamics(q[rows], dq[rows], ddq[rows],
                                               hang(model)(t[rows])))
    Z = np.concatenate([W, -J], axis=-1).reshape(-1, W.shape[-1] + 3)
    n_b = W.shape[-1]
    bound = 0.05 * np.sqrt(np.diag(np.linalg.inv(Z.T @ Z))[:n_b] / 10.0)
    assert se(torque_only, "on") == pytest.approx(bound, rel=0.1)
    assert np.median(se(torque_only, "on") / se(torque_only, "off")) > 1.0
