"""legid-excite and legid-record --excitation FILE (issue 17).

Expected values come from physics, not from the code under test: the joint limits from the
URDF, torques from pinocchio's RNEA on the whole fixed-base robot (not the limb regressor the
design uses), derivatives by numerical differentiation of the sampled positions, and the tracked
motion from the PyBullet simulation.
"""

from __future__ import annotations

import dataclasses
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from legid.errors import RecordingError
from legid.excitation.fourier import RestingFourier, random_start
from legid.excitation.plan import Excitation, ExcitationSettings, Trajectory, design_excitation
from legid.excitation.trajectory_file import csv_text, read_trajectory, write_mcap_file
from legid.model import RobotModel
from legid.regressors import BaseMotion
from legid.schema import STANDARD_GRAVITY
from tests.smooth_motion import hang_case

PAPER16 = Path(str(resources.files("recorder") / "robots" / "paper16.urdf"))
GO1 = Path(__file__).resolve().parents[1] / ".." / "shared" / "external" / "unitree-urdfs" / \
    "go1.urdf"
#: A small design: 2 periods of 2 s, 3 harmonics, one start, a short budget.
SMALL = ExcitationSettings(duration_s=4.0, frequency_hz=0.5, harmonics=3, starts=1,
                           time_budget_s=20.0, rate_hz=1000.0)


def test_resting_series_is_at_rest_at_every_period_and_its_derivatives_match() -> None:
    fourier = RestingFourier(3, 4, 0.25)
    x = random_start(fourier, np.zeros(3), np.full(3, 0.5), np.random.default_rng(3))
    series = fourier.series(x)
    q, dq, ddq = series.evaluate(np.array([0.0, 4.0, 8.0]))
    assert np.max(np.abs(dq)) < 1e-12 and np.max(np.abs(ddq)) < 1e-12
    t = np.linspace(0.0, 4.0, 40001)
    q, dq, ddq = series.evaluate(t)
    assert np.allclose(np.gradient(q, t, axis=0)[1:-1], dq[1:-1], atol=1e-6)
    assert np.allclose(np.gradient(dq, t, axis=0)[1:-1], ddq[1:-1], atol=1e-5)
    assert np.ptp(q, axis=0) == pytest.approx(np.full(3, 1.0), rel=0.02)  # reach 0.5 each side


def _model(path: Path) -> RobotModel:
    if not path.is_file():
        pytest.skip(f"{path} is not available")
    return RobotModel.from_urdf_file(path)


@pytest.fixture(scope="module", params=["paper16", "go1"])
def designed(request: pytest.FixtureRequest) -> tuple[RobotModel, Excitation]:
    model = _model(PAPER16 if request.param == "paper16" else GO1)
    limb = model.limbs[0].name
    return model, design_excitation(model, SMALL, limbs=[limb])


def _rnea(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """Joint torques of the fixed-base robot, body upright, from pinocchio's RNEA."""
    pm = model.pinocchio_model
    pm.gravity = pin.Motion(np.array([0, 0, -STANDARD_GRAVITY, 0, 0, 0]))
    data = pm.createData()
    names = model.joint_names
    return np.array([pin.rnea(pm, data, *(_config(pm, names, row) for row in rows))
                     for rows in q])


def _config(pm: pin.Model, names: tuple[str, ...], values: np.ndarray) -> np.ndarray:
    return np.array([values[names.index(pm.names[j])] for j in range(1, pm.njoints)])


def test_design_keeps_every_urdf_limit_and_starts_and_ends_at_rest(
        designed: tuple[RobotModel, Excitation]) -> None:
    model, excitation = designed
    traj = excitation.trajectory
    pm = model.pinocchio_model
    idx = [pm.joints[pm.getJointId(j)].idx_q for j in traj.joint_names]
    lower, upper = pm.lowerPositionLimit[idx], pm.upperPositionLimit[idx]
    assert np.all(traj.q > lower) and np.all(traj.q < upper)
    assert np.all(np.abs(traj.dq) < pm.velocityLimit[idx])
    step = max(1, traj.t_s.size // 400)
    tau = _rnea(model, np.stack([traj.q[::step], traj.dq[::step], traj.ddq[::step]], axis=1))
    assert np.all(np.abs(tau) < pm.effortLimit[idx])
    # at rest at both ends: t = 0 and the end of the last period (one sample past the file)
    series = next(iter(excitation.limbs.values())).design.series
    _, dq_end, ddq_end = series.evaluate(np.array([SMALL.duration_s]))
    assert np.max(np.abs(traj.dq[0])) == 0 and np.max(np.abs(traj.ddq[0])) == 0
    assert np.max(np.abs(dq_end)) < 1e-9 and np.max(np.abs(ddq_end)) < 1e-9
    # the samples are the derivatives of each other
    dt = traj.t_s[1] - traj.t_s[0]
    assert np.allclose(np.gradient(traj.q, dt, axis=0)[2:-2], traj.dq[2:-2],
                       atol=2e-3 * np.max(np.abs(traj.dq)))
    # the limbs not designed rest
    moving = {j for limb in excitation.limbs.values() for j in limb.joints}
    for k, name in enumerate(traj.joint_names):
        if name not in moving:
            assert np.ptp(traj.q[:, k]) == 0


def test_design_improves_the_criterion_over_its_start(
        designed: tuple[RobotModel, Excitation]) -> None:
    _, excitation = designed
    for limb in excitation.limbs.values():
        assert limb.design.criterion_value < limb.design.start_value
        assert limb.prediction.log_det > limb.start_prediction.log_det
        assert np.all(np.isfinite(limb.prediction.standard_errors))


def test_condition_criterion_lowers_the_condition_number() -> None:
    model = _model(PAPER16)
    settings = ExcitationSettings(**{**SMALL.__dict__, "criterion": "condition"})
    limb = design_excitation(model, settings, limbs=["LF"]).limbs["LF"]
    assert limb.prediction.condition_number < limb.start_prediction.condition_number


def test_csv_and_mcap_read_back_equal(tmp_path: Path,
                                      designed: tuple[RobotModel, Excitation]) -> None:
    _, excitation = designed
    traj = excitation.trajectory
    csv = tmp_path / "t.csv"
    csv.write_text(csv_text(traj), encoding="utf-8")
    mcap = tmp_path / "t.mcap"
    write_mcap_file(traj, mcap, {"note": "test"})
    # CSV: 12 significant digits; MCAP: float64 values exact, times to the nanosecond
    for path, rtol in ((csv, 1e-11), (mcap, 0.0)):
        back = read_trajectory(path)
        assert back.joint_names == traj.joint_names
        assert np.allclose(back.t_s, traj.t_s, rtol=0.0, atol=1e-9)
        for a, b in ((back.q, traj.q), (back.dq, traj.dq), (back.ddq, traj.ddq)):
            assert np.allclose(a, b, rtol=rtol, atol=1e-300)


@pytest.mark.parametrize("content, expected", [
    ("", "expected a CSV header"),
    ("time,a.position\n0,1\n", "expected a CSV header"),
    ("time_s,a.position,a.velocity,a.accel\n0,1,2,3\n", "expected columns"),
    ("time_s,a.position,a.velocity,a.acceleration\n0,1,2,x\n", "a row is not"),
    ("time_s,a.position,a.velocity,a.acceleration\n0,1,2,3\n", "at least 2 points"),
    ("time_s,a.position,a.velocity,a.acceleration\n0,1,2,3\n0,1,2,3\n", "increasing times"),
])
def test_bad_trajectory_files_are_one_line_errors(tmp_path: Path, content: str,
                                                  expected: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(RecordingError, match=expected) as info:
        read_trajectory(path)
    assert "\n" not in str(info.value)


def test_bad_files_exit_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    from recorder.cli import main as record_main

    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 64)
    assert record_main(["--excitation", str(bad), "--out", str(tmp_path / "o.mcap")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.mcap" in err
    other = tmp_path / "other.csv"
    other.write_text("time_s,j.position,j.velocity,j.acceleration\n0,0,0,0\n0.001,0,0,0\n",
                     encoding="utf-8")
    assert record_main(["--excitation", str(other), "--out", str(tmp_path / "o.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "does not fit this robot" in err
    assert not (tmp_path / "o.mcap").exists()


def test_playback_tracks_the_file(tmp_path: Path,
                                  designed: tuple[RobotModel, Excitation]) -> None:
    from recorder.scenarios import ScenarioConfig, simulate

    model, excitation = designed
    traj = excitation.trajectory
    rate = 1.0 / (traj.t_s[1] - traj.t_s[0])
    path = tmp_path / "t.csv"
    path.write_text(csv_text(traj), encoding="utf-8")
    urdf = None if model.limbs[0].name == "LF" else GO1
    result = simulate(ScenarioConfig(scenario="hang", profile="ideal", excitation="file",
                                     excitation_file=path, duration_s=SMALL.duration_s,
                                     joint_rate_hz=rate, imu_rate_hz=rate, urdf=urdf))
    order = [traj.joint_names.index(j) for j in result.joints.names]
    planned = traj.q[: result.q.shape[0], order]
    moving = np.ptp(planned, axis=0) > 0
    rms = np.sqrt(np.mean((result.q - planned) ** 2, axis=0))[moving]
    amplitude = 0.5 * np.ptp(planned, axis=0)[moving]
    assert np.all(rms < 0.02 * amplitude), rms / amplitude


def test_excite_command_writes_three_files_and_refuses_to_overwrite(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from legid.excite_cli import main

    out = tmp_path / "traj.csv"
    args = ["--out", str(out), "--limb", "LF", "--duration", "2", "--base-frequency", "0.5",
            "--harmonics", "3", "--starts", "1", "--time-budget", "5", "--rate", "200",
            "--no-reference", "--quiet"]
    assert main(args) == 0
    report = capsys.readouterr().out
    assert "condition number" in report and "b32" in report
    assert all((tmp_path / f"traj.{ext}").is_file() for ext in ("csv", "mcap", "json"))
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists" in err
    assert main([*args[:2], "--limb", "XX", "--force"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--limb" in err


def test_trajectory_columns_by_name() -> None:
    t = np.arange(3.0)
    traj = Trajectory(t, ("a", "b"), np.c_[t, -t], np.zeros((3, 2)), np.zeros((3, 2)))
    q, _, _ = traj.columns(["b"])
    assert q[:, 0].tolist() == [0.0, -1.0, -2.0]


def test_playback_holds_resting_legs_still(tmp_path: Path,
                                           designed: tuple[RobotModel, Excitation]) -> None:
    """Joints the file keeps at rest stay nearly at rest: a diagonal PD made paper16's straight
    hanging legs oscillate at the effort limit (3.7 rad/s RMS); what remains is the simulator's
    explicit Coulomb friction flipping sign at rest, one step's worth of it: fc·dt·(M⁻¹)_jj."""
    from recorder.scenarios import ScenarioConfig, simulate

    model, excitation = designed
    traj = excitation.trajectory
    path = tmp_path / "t.csv"
    path.write_text(csv_text(traj), encoding="utf-8")
    urdf = None if model.limbs[0].name == "LF" else GO1
    result = simulate(ScenarioConfig(scenario="hang", profile="ideal", excitation="file",
                                     excitation_file=path, duration_s=1.0, urdf=urdf))
    order = [traj.joint_names.index(j) for j in result.joints.names]
    resting = np.ptp(traj.q[:, order], axis=0) == 0
    assert resting.any()
    pm = model.pinocchio_model
    rest = traj.q[0, order]
    config = np.array([rest[result.joints.names.index(pm.names[j])] for j in range(1, pm.njoints)])
    minv = pin.computeMinverse(pm, pm.createData(), config)
    minv = np.triu(minv) + np.triu(minv, 1).T
    rows = np.abs(minv).sum(axis=1)  # every joint's friction flipping at once
    rows = np.array([rows[pm.joints[pm.getJointId(j)].idx_v] for j in result.joints.names])
    one_step = 1.0 * 1e-3 * rows  # fc = 1 N·m, dt = 1 ms [rad/s]
    assert np.all(np.max(np.abs(result.dq[:, resting]), axis=0) < 2.0 * one_step[resting])
    effort = np.array([pm.effortLimit[pm.joints[pm.getJointId(j)].idx_v]
                       for j in result.joints.names])
    assert np.all(np.abs(result.tau[:, resting]) < 0.5 * effort[resting])


def test_joints_of_a_limb_reverse_together_and_keep_the_speed_floor(
        designed: tuple[RobotModel, Excitation]) -> None:
    """Every joint's velocity (the sampled output) changes sign only in the windows around the
    start and the middle of each period, and outside them stays above the analysis' `min_speed`
    (0.02 rad/s) with room: at least half the design's floor (the shrink towards the mean
    posture that keeps the limits on the fine grid may cut into the floor)."""
    _, excitation = designed
    settings = excitation.settings
    plan = settings.reversals
    assert plan is not None
    period = 1.0 / settings.used_frequency_hz
    traj = excitation.trajectory
    _, distance = plan.phase(traj.t_s, period)
    for limb in excitation.limbs.values():
        _, dq, _ = traj.columns(limb.joints)
        outside = distance > 0.0
        assert np.min(np.abs(dq[outside])) >= 0.5 * plan.min_speed > 0.02
        flips = np.flatnonzero(np.any(np.diff(np.sign(dq), axis=0) != 0, axis=1))
        flips = flips[np.abs(dq[flips + 1]).max(axis=1) > 1e-9]  # the rest instants: q̇ = 0
        assert np.all(distance[flips] <= 0.0)
        # the joints share the reversals: each joint's sign in a half period is one constant
        first = (np.mod(traj.t_s, period) < 0.5 * period) & outside
        assert np.all(np.abs(np.sign(dq[first]).sum(axis=0)) == first.sum())
        # and the analysis is predicted to keep most samples (every joint moving)
        assert limb.prediction.kept_share > 0.3


def test_free_series_keep_far_fewer_samples_for_the_analysis() -> None:
    """Without the shared reversals the optimized series reverse anywhere: the share of the
    rows `legid-analyze` keeps (each joint's where it is faster than 0.02 rad/s, 0.25 s away
    from its slower samples, relaxed as the analysis relaxes it) falls below the synchronized
    design's. (With the per-joint selection the gap is smaller than with every joint moving:
    51 % against 68 % here, 2–8 % against 65 % before. At |q̈| ≤ 5 rad/s², where the free
    series can reverse quickly; at the default 2 rad/s² they reverse less: 68 % against 72 %.)"""
    model = _model(PAPER16)
    settings = ExcitationSettings(duration_s=10.0, starts=1, time_budget_s=20.0,
                                  max_acceleration=5.0)
    sync = design_excitation(model, settings, limbs=["LF"]).limbs["LF"].prediction
    free_settings = ExcitationSettings(duration_s=10.0, starts=1, time_budget_s=20.0,
                                       synchronized=False, max_acceleration=5.0)
    free = design_excitation(model, free_settings, limbs=["LF"]).limbs["LF"].prediction
    assert sync.kept_share > 0.6
    assert free.kept_share < 0.9 * sync.kept_share


def test_sensor_prediction_reduces_to_the_torque_noise_bound() -> None:
    """With the torque sensor as the only noise, the filtered sandwich equals σ²(WᵀW)⁻¹ (the
    smoothing kernel sums to one and the rows are smooth), and it does not depend on the
    interpolation stride."""
    from legid.excitation.noise import SensorNoise, sensor_covariance

    case = hang_case(_model(PAPER16))
    regressor, base, theta, motion, kept = (case.regressor, case.base, case.theta, case.motion,
                                            case.kept)
    q, dq, ddq = case.q, case.dq, case.ddq
    assert np.min(np.abs(dq)) > 0.02
    W = base.reduce(regressor.inverse_dynamics(q, dq, ddq, motion))[kept]
    A = np.einsum("knb,knc->bc", W, W)
    bound = np.sqrt(np.diag(0.05**2 * np.linalg.inv(A)))
    torque_only = SensorNoise(torque=0.05, encoder_bits=0, gyro_density=0.0, accel_density=0.0,
                              gyro_bias=0.0, accel_bias=0.0)
    se = [np.sqrt(np.diag(sensor_covariance(regressor, base, theta, q, dq, ddq, motion, kept,
                                            1000.0, torque_only, stride=s))) for s in (1, 5)]
    assert se[0] == pytest.approx(bound, rel=0.1)
    assert se[1] == pytest.approx(se[0], rel=0.02)
    full = np.sqrt(np.diag(sensor_covariance(regressor, base, theta, q, dq, ddq, motion, kept,
                                             1000.0)))
    assert np.all(full >= se[1] * (1 - 1e-9))
    # A bias estimated with θ under a vague prior: the marginal of the augmented least squares
    # (its columns ∂τ/∂f stacked here), whatever its σ; propagated, it grows with σ.
    vague = dataclasses.replace(torque_only, accel_bias=100.0)
    W_all = base.reduce(regressor.inverse_dynamics(q, dq, ddq, motion))
    J = np.stack([base.reduce(regressor.inverse_dynamics(q, dq, ddq, BaseMotion(
        motion.angular_velocity, motion.angular_acceleration, motion.specific_force + e)))
        @ theta for e in np.eye(3)], axis=-1) - (W_all @ theta)[..., None]
    rows = np.concatenate([W_all, J], axis=-1)[kept].reshape(-1, len(base.names) + 3)
    marginal = np.sqrt(np.diag(0.05**2 * np.linalg.inv(rows.T @ rows))[: len(base.names)])
    estimated = np.sqrt(np.diag(sensor_covariance(regressor, base, theta, q, dq, ddq, motion,
                                                  kept, 1000.0, vague, stride=1)))
    assert estimated == pytest.approx(marginal, rel=0.1)
    propagated = np.sqrt(np.diag(sensor_covariance(
        regressor, base, theta, q, dq, ddq, motion, kept, 1000.0, vague, stride=1,
        accel_bias="off")))
    assert np.median(propagated / estimated) > 10


def test_the_bias_aware_criterion_is_the_nuisance_marginal_and_its_gradient_is_exact() -> None:
    """The d-optimal criterion with the accelerometer bias: its value is log det of θ's marginal
    covariance with β estimated (the Schur complement of the augmented information, computed
    here from the stacked columns), and its analytic gradient matches central differences."""
    from legid.base_parameters import structural_base_parameters
    from legid.excitation.design import LimbProblem
    from legid.excitation.fourier import random_start
    from legid.excitation.limits import JointLimits
    from legid.excitation.plan import hang
    from legid.regressors import BaseMotion, LimbRegressor

    model = _model(PAPER16)
    limb = model.limbs[0]
    regressor = LimbRegressor(model, limb.name)
    base = structural_base_parameters(regressor, moving_base=False, seed=1)
    limits = JointLimits.from_model(model, limb.joints, max_acceleration=5.0)
    fourier = RestingFourier(len(limb.joints), 3, 0.5)
    problem = LimbProblem(regressor, base, limits, fourier, hang(model), accel_bias=0.0098,
                          samples=60)
    x = random_start(fourier, limits.centre, 0.3 * np.ones(len(limb.joints)),
                     np.random.default_rng(2))
    W, _ = problem._rows_and_partials(x)
    A = base.reduce(W).reshape(-1, len(base.names))
    q = problem._P @ x
    M = q.shape[0]
    J = np.stack([regressor.inverse_dynamics(q, np.zeros_like(q), np.zeros_like(q), BaseMotion(
        np.zeros((M, 3)), np.zeros((M, 3)), np.tile(e, (M, 1)))) @ problem.delta
        for e in np.eye(3)], axis=-1).reshape(-1, 3)
    info = np.block([[A.T @ A, A.T @ J], [J.T @ A, J.T @ J + np.eye(3) / problem.bias_weight]])
    marginal = np.linalg.inv(np.linalg.inv(info)[: A.shape[1], : A.shape[1]])
    expected = -(np.linalg.slogdet(marginal)[1] - A.shape[1] * np.log(M))
    assert problem.objective(x) == pytest.approx(expected, rel=1e-9, abs=1e-8)
    grad = problem.gradient(x)
    h = 1e-6
    for i in np.random.default_rng(0).choice(x.size, 6, replace=False):
        e = np.zeros_like(x)
        e[i] = h
        fd = (problem.objective(x + e) - problem.objective(x - e)) / (2 * h)
        assert fd == pytest.approx(grad[i], rel=2e-3, abs=2e-3 * np.max(np.abs(grad)))
