"""Scenarios ``hang``, ``shake`` and ``trot``: simulate, measure and describe a recording.

``hang`` (paper §4): the body is lifted and welded to the world, the feet hang free, every joint
is driven by its excitation. ``shake``: the same, but the body follows a prescribed smooth 6-DoF
motion (a floating base held by a fixed constraint whose target moves every step), the case in
which IMU decoupling matters. ``trot``: the floating robot stands on a ground plane and trots
(``recorder.gait``); the ground's wrench on every foot is recorded as ``/contacts/<foot>``. The
IMU is always computed from the body's actual simulated motion.

Per step k (``dt = 1 / joint_rate_hz``): read (q_k, v_k), choose the motor torque τ_k, apply the
net torque ``τ_k − fv·v_k − fc·sgn(v_k) − fo``, step. ``effort`` records τ_k, the torque the
analyzer models as ``H·δ + fv q̇ + fc sgn(q̇) + fo``; ``ddq[k] = (v[k+1] − v[k]) / dt`` is the
forward dynamics at step k exactly (semi-implicit Euler).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata as _dist
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid import schema
from legid.errors import SimulationError, UsageError
from legid.model import RobotModel
from legid.recording import ImuSamples, JointSamples, PoseSamples, WrenchSamples
from recorder import excitation as exc
from recorder import sensors
from recorder.contacts import LimbContacts
from recorder.gait import TrotParameters, parse_stand_pose
from recorder.sim import BaseState, Simulation, strip_unresolved_meshes
from recorder.trot_control import TrotController
from recorder.truth import true_parameters, truth_record

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]

PAPER16_URDF = Path(__file__).resolve().parent / "robots" / "paper16.urdf"
SCENARIOS = ("hang", "shake", "trot")
EXCITATIONS = ("auto", "table2", "sinusoids", "multisine", "fourier")
MULTISINE_FREQUENCIES_HZ = (0.25, 0.5, 0.75, 1.0)  # [Hz] around Table II's 0.5 Hz
PIN_MAX_FORCE = 1.0e6  # [N] the shake constraint must never saturate
CONTROL_BANDWIDTH_HZ = 8.0  # [Hz] joint PD for trajectory excitations
CONTROL_DAMPING = 1.0  # critical damping of the joint PD
GROUND_CLEARANCE_M = 0.001  # [m] the trot starts with the feet this high above the ground
FALLEN_HEIGHT_FRACTION = 0.6  # a trot whose base sinks below this share of its height fell


@dataclass(frozen=True)
class ShakeMotion:
    """Prescribed body motion: per-axis sines on position and roll/pitch/yaw, ramped in.

    offset_i(t) = s(t)·A_i·sin(2π f_i t) with the smooth ramp s(t) = (1 − cos(π t / T)) / 2 for
    t < T (1 afterwards), so the motion starts at rest.
    """

    translation_m: Vec3 = (0.02, 0.02, 0.03)
    translation_hz: Vec3 = (0.7, 0.9, 1.1)
    rotation_rad: Vec3 = (0.05, 0.06, 0.04)
    rotation_hz: Vec3 = (0.6, 0.8, 0.5)
    ramp_s: float = 0.5

    def pose(self, t: float, origin: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(3,) position [m] and (3, 3) world_from_base at time ``t`` [s]."""
        ramp = 1.0 if t >= self.ramp_s else 0.5 * (1.0 - np.cos(np.pi * t / self.ramp_s))
        p = origin + ramp * np.array(self.translation_m) * np.sin(
            2.0 * np.pi * np.array(self.translation_hz) * t
        )
        rpy = ramp * np.array(self.rotation_rad) * np.sin(
            2.0 * np.pi * np.array(self.rotation_hz) * t
        )
        return p, _rotation_rpy(rpy)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {
            "translation_m": list(self.translation_m),
            "translation_hz": list(self.translation_hz),
            "rotation_rpy_rad": list(self.rotation_rad),
            "rotation_hz": list(self.rotation_hz),
            "ramp_s": self.ramp_s,
        }


@dataclass(frozen=True)
class ScenarioConfig:
    """Everything that defines a recording (shared by the CLI).

    Attributes:
        scenario: ``hang``, ``shake`` or ``trot``.
        profile: sensor profile (``ideal``, ``realistic``).
        seed: seeds every random draw. duration_s: [s].
        joint_rate_hz: joint sampling rate = simulation rate [Hz].
        imu_rate_hz: IMU rate [Hz]; must divide ``joint_rate_hz``.
        excitation: ``auto`` (Table II for paper16, Fourier trajectories otherwise),
            ``table2``, ``sinusoids`` (with ``sinusoids``), ``multisine``, ``fourier``.
        sinusoids: ``"KEY=a,omega,b;..."`` for ``excitation="sinusoids"``.
        urdf: robot description file; None for the embedded paper16.
        fv, fc, fo: friction on every joint [N·m·s/rad, N·m, N·m].
        base_height_m: height of the base link origin [m].
        shake: the prescribed body motion of ``shake``.
        trot: gait timing and size of ``trot`` (``recorder.gait.TrotParameters``).
        stand_pose: ``"KEY=rad;..."`` standing angles for ``trot`` (None: found by inverse
            kinematics with the feet below their zero-pose points).
    """

    scenario: str = "hang"
    profile: str = "ideal"
    seed: int = 1
    duration_s: float = 4.0
    joint_rate_hz: float = 1000.0
    imu_rate_hz: float = 1000.0
    excitation: str = "auto"
    sinusoids: str | None = None
    urdf: Path | None = None
    fv: float = 1.0
    fc: float = 1.0
    fo: float = 0.0
    base_height_m: float = 1.5
    shake: ShakeMotion = field(default_factory=ShakeMotion)
    trot: TrotParameters = field(default_factory=TrotParameters)
    stand_pose: str | None = None


@dataclass(frozen=True)
class SimulationResult:
    """A simulated recording and its exact truth.

    Attributes:
        joints: measured joint states (after the sensor profile); effort = measured τ_motor.
        imu: measured IMU samples (after the sensor profile).
        commanded: the exact motor torques τ_motor.
        base_pose: world_from_base (URDF base link) at every joint sample.
        q, dq, ddq: (N, J) exact joint position [rad], velocity [rad/s], acceleration [rad/s²]
            with ddq[k] = (dq[k+1] − dq[k]) / dt.
        tau: (N, J) exact motor torque [N·m].
        omega, omega_dot, specific_force: (N, 3) exact IMU signals in the IMU frame at every
            joint sample [rad/s, rad/s², m/s²].
        prescribed_position: (N, 3) / prescribed_rotation: (N, 3, 3) the shake target of the
            base link (the welded pose for ``hang``).
        urdf: the URDF text; metadata: the ``legid`` record; truth: ``legid.truth`` record;
        parameters: true parameter values by name.
    """

    joints: JointSamples
    imu: ImuSamples
    commanded: JointSamples
    base_pose: PoseSamples
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    tau: FloatArray
    omega: FloatArray
    omega_dot: FloatArray
    specific_force: FloatArray
    prescribed_position: FloatArray
    prescribed_rotation: FloatArray
    urdf: str
    metadata: dict[str, str]
    truth: dict[str, str]
    parameters: dict[str, float]
    contacts: dict[str, WrenchSamples] = field(default_factory=dict)


Progress = Callable[[int, int], None]


def simulate(config: ScenarioConfig, *, progress: Progress | None = None) -> SimulationResult:
    """Run the scenario and apply the sensor profile (no file I/O besides reading the URDF).

    Raises:
        UsageError: inconsistent configuration. ModelError: unusable URDF.
        SimulationError: the motion left the joint limits or the simulation failed.
    """
    _check(config)
    urdf_text, urdf_dir, robot_name = _load_urdf(config.urdf)
    model = RobotModel.from_urdf(strip_unresolved_meshes(urdf_text, urdf_dir))
    prof = sensors.profile(config.profile)
    dt = 1.0 / config.joint_rate_hz
    n = round(config.duration_s * config.joint_rate_hz)
    stride = round(config.joint_rate_hz / config.imu_rate_hz)
    rng = np.random.default_rng(config.seed)
    if config.scenario == "trot":
        run = _run_trot(config, model, urdf_text, urdf_dir, n, dt, progress)
    else:
        run = _run_attached(config, urdf_text, urdf_dir, n, dt, rng, progress)
    names, q, dq, tau = run.names, run.q, run.dq, run.tau
    _check_limits(names, q, run.lower, run.upper)
    j = len(names)
    fv, fc, fo = (np.full(j, value) for value in (config.fv, config.fc, config.fo))

    ddq = np.diff(dq, axis=0) / dt
    imu_link = model.imu_link or model.base_link
    states = run.states
    truth_imu = sensors.ideal_imu(
        states, dt, imu_position_in_base=model.imu_position_in_base,
        base_from_imu=model.imu_rotation_in_base,
    )
    t_ns = (np.arange(n, dtype=np.int64) * round(dt * 1e9)).astype(np.int64)
    q_m, dq_m, tau_m = sensors.measure_joints(q[:n], dq[:n], tau, prof, rng, dt)
    imu_rows = np.arange(0, n, stride)
    gyro, accel = sensors.measure_imu(
        truth_imu.omega[imu_rows], truth_imu.specific_force[imu_rows], prof, rng,
        config.imu_rate_hz,
    )
    joints = JointSamples(t_ns, names, q_m, dq_m, tau_m)
    commanded = JointSamples(t_ns, names, q[:n].copy(), dq[:n].copy(), tau.copy())
    imu = ImuSamples(t_ns[imu_rows], imu_link, truth_imu.orientation_xyzw[imu_rows], gyro, accel)
    base_pose = PoseSamples(
        t_ns, "world", model.base_link,
        states.position[:n].copy(),
        states.rotation_xyzw[:n].copy(),
    )
    contacts = {
        foot: WrenchSamples(t_ns, "world", force, torque)
        for foot, (force, torque) in run.contacts.items()
    }
    parameters = true_parameters(model, names, fv=fv, fc=fc, fo=fo)
    metadata = _metadata(config, model, robot_name, run.drive)
    return SimulationResult(
        joints=joints, imu=imu, commanded=commanded, base_pose=base_pose,
        q=q[:n].copy(), dq=dq[:n].copy(), ddq=ddq, tau=tau,
        omega=truth_imu.omega, omega_dot=truth_imu.omega_dot,
        specific_force=truth_imu.specific_force,
        prescribed_position=run.target_position, prescribed_rotation=run.target_rotation,
        urdf=urdf_text, metadata=metadata, truth=truth_record(parameters),
        parameters=parameters, contacts=contacts,
    )


@dataclass(frozen=True)
class _Run:
    """The raw outcome of a scenario's simulation loop (N steps, N + 1 states)."""

    names: tuple[str, ...]
    q: FloatArray  # (N + 1, J)
    dq: FloatArray  # (N + 1, J)
    tau: FloatArray  # (N, J)
    states: BaseState  # N + 1 rows
    target_position: FloatArray  # (N, 3)
    target_rotation: FloatArray  # (N, 3, 3)
    lower: FloatArray
    upper: FloatArray
    drive: dict[str, Any]
    contacts: dict[str, tuple[FloatArray, FloatArray]]  # foot -> (N, 3) force, (N, 3) torque


def _run_attached(
    config: ScenarioConfig,
    urdf_text: str,
    urdf_dir: Path | None,
    n: int,
    dt: float,
    rng: np.random.Generator,
    progress: Progress | None,
) -> _Run:
    """``hang`` and ``shake``: the body welded or moved by a constraint, the feet free."""
    origin = np.array([0.0, 0.0, config.base_height_m])
    fixed = config.scenario == "hang"
    with Simulation(urdf_text, dt=dt, fixed_base=True, base_position=origin,
                    urdf_dir=urdf_dir) as helper:
        names = helper.joint_names
        drive = _make_drive(config, names, helper, rng)
        q0, v0 = drive.initial_state()
    j = len(names)
    fv, fc, fo = (np.full(j, value) for value in (config.fv, config.fc, config.fo))

    q = np.empty((n + 1, j))
    dq = np.empty((n + 1, j))
    tau = np.empty((n, j))
    base_rows = np.empty((n + 1, 13))
    target_p = np.empty((n, 3))
    target_r = np.empty((n, 3, 3))
    with Simulation(urdf_text, dt=dt, fixed_base=fixed, base_position=origin,
                    urdf_dir=urdf_dir) as sim:
        sim.reset_joints(q0, v0)
        if not fixed:
            p, r = config.shake.pose(0.0, origin)
            sim.pin_base(p, r, PIN_MAX_FORCE)
        for k in range(n + 1):
            q[k], dq[k] = sim.joint_state()
            base_rows[k] = sim.base_sample()
            if k == n:
                break
            t = k * dt
            target_p[k], target_r[k] = config.shake.pose(t, origin) if not fixed else (
                origin, np.eye(3)
            )
            tau[k] = drive.torque(t, q[k], dq[k])
            net = tau[k] - fv * dq[k] - fc * np.sign(dq[k]) - fo
            if not fixed:
                p, r = config.shake.pose(t + dt, origin)
                sim.move_pin(p, r, PIN_MAX_FORCE)
            sim.step(net)
            if progress is not None and (k % 500 == 0 or k == n - 1):
                progress(k + 1, n)
        lower, upper = sim.lower, sim.upper
        states = sim.base_states(base_rows)
    return _Run(names, q, dq, tau, states, target_p, target_r, lower, upper,
                drive.describe(), {})


def _run_trot(
    config: ScenarioConfig,
    model: RobotModel,
    urdf_text: str,
    urdf_dir: Path | None,
    n: int,
    dt: float,
    progress: Progress | None,
) -> _Run:
    """``trot``: the floating robot on flat ground, driven by :class:`TrotController`."""
    with Simulation(urdf_text, dt=dt, fixed_base=False, base_position=(0.0, 0.0, 10.0),
                    urdf_dir=urdf_dir) as probe:
        names = probe.joint_names
        mass = probe.total_mass()
        lower, upper = probe.lower, probe.upper
    j = len(names)
    fv, fc, fo = (np.full(j, value) for value in (config.fv, config.fc, config.fo))
    stand = parse_stand_pose(config.stand_pose, names) if config.stand_pose else None
    controller = TrotController(
        model, names,
        total_mass=mass, lower=lower, upper=upper, dt=dt,
        friction=(config.fv, config.fc, config.fo), parameters=config.trot,
        stand_pose=stand,
    )
    origin = np.array([0.0, 0.0, controller.height + GROUND_CLEARANCE_M])
    q = np.empty((n + 1, j))
    dq = np.empty((n + 1, j))
    tau = np.empty((n, j))
    base_rows = np.empty((n + 1, 13))
    feet = [limb.foot for limb in model.limbs]
    with Simulation(urdf_text, dt=dt, fixed_base=False, base_position=origin,
                    urdf_dir=urdf_dir) as sim:
        sim.add_ground(lateral_friction=config.trot.foot_friction)
        contacts = LimbContacts(sim, model.limbs, n)
        for foot in feet:
            for link in contacts.links_of(foot):
                sim.set_link_friction(link, config.trot.foot_friction)
        sim.reset_joints(controller.q_stand)
        for k in range(n + 1):
            q[k], dq[k] = sim.joint_state()
            base_rows[k] = sim.base_sample()
            if k == n:
                break
            position, rotation, velocity, omega = sim.base_link_state(base_rows[k])
            if position[2] < FALLEN_HEIGHT_FRACTION * controller.height:
                raise SimulationError(
                    f"the robot fell at t = {k * dt:.2f} s (base at {position[2]:.3f} "
                    f"m, standing height {controller.height:.3f} m); try a slower --trot-speed, "
                    "a longer --trot-period or another --stand-pose"
                )
            tau[k] = controller.torque(k * dt, q[k], dq[k], position, rotation, velocity, omega)
            sim.step(tau[k] - fv * dq[k] - fc * np.sign(dq[k]) - fo)
            contacts.record(k)
            if progress is not None and (k % 500 == 0 or k == n - 1):
                progress(k + 1, n)
        states = sim.base_states(base_rows)
    touched = np.flatnonzero(np.abs(contacts.base_force).sum(axis=1) > 0.0)
    if touched.size:
        raise SimulationError(
            f"the robot's body touched the ground at t = {touched[0] * dt:.2f} s (a contact on "
            "no limb, which no /contacts topic carries); try a slower --trot-speed or a "
            "higher --stand-height"
        )
    drive = controller.describe()
    drive["contacts"] = ("ground wrench on every link of each limb, summed per limb, in the world "
                         "frame, torque about the foot link origin; sample k is the contact "
                         "during step k → k + 1")
    return _Run(names, q, dq, tau, states, states.position[:n].copy(),
                states.world_from_base[:n].copy(), lower, upper, drive, contacts.wrenches())


def record(
    config: ScenarioConfig,
    out: str | Path,
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> SimulationResult:
    """Simulate and write the MCAP log ``out`` (refused if it exists, unless ``force``)."""
    from recorder.mcap_writer import write_mcap

    target = Path(out)
    if target.exists() and not force:
        raise UsageError(f"{target} already exists; choose another --out or pass --force")
    result = simulate(config, progress=progress)
    measured_differs = not sensors.profile(config.profile).is_ideal
    write_mcap(
        target, joints=result.joints, imu=result.imu, urdf=result.urdf,
        metadata=result.metadata, truth=result.truth, contacts=result.contacts or None,
        commanded=result.commanded if measured_differs else None,
        base_pose=result.base_pose, force=force,
    )
    return result


# ---------------------------------------------------------------------- drives
class _TorqueDrive:
    """Open-loop motor torques (Table II, user sinusoids, multisine); starts at equilibrium."""

    def __init__(self, source: exc.TorqueSinusoids | exc.TorqueMultisine, q0: FloatArray):
        self._source = source
        self._q0 = q0

    def initial_state(self) -> tuple[FloatArray, FloatArray]:
        return self._q0, np.zeros_like(self._q0)

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        return self._source.torque(t)

    def describe(self) -> dict[str, Any]:
        out = self._source.describe()
        out["initial_posture"] = "static equilibrium under the bias torques, at rest"
        out["q0"] = self._q0.tolist()
        return out


class _TrajectoryDrive:
    """PD + feedforward (fixed-base inverse dynamics + friction) along a Fourier trajectory."""

    def __init__(
        self, trajectory: exc.FourierTrajectory, helper: Simulation, config: ScenarioConfig
    ) -> None:
        self._trajectory = trajectory
        self._helper = helper
        q0, _, _ = trajectory.state(0.0)
        inertia = np.clip(np.diag(helper.mass_matrix(q0)), 1e-4, None)
        w = 2.0 * np.pi * CONTROL_BANDWIDTH_HZ
        self._kp = inertia * w * w
        self._kd = inertia * 2.0 * CONTROL_DAMPING * w
        self._friction = (config.fv, config.fc, config.fo)
        # Feed-forward inverse dynamics are precomputed here: the helper is closed afterwards.
        self._ff_cache: dict[int, FloatArray] = {}
        self._dt = 1.0 / config.joint_rate_hz
        n = round(config.duration_s * config.joint_rate_hz)
        for k in range(n):
            qd, dqd, ddqd = trajectory.state(k * self._dt)
            self._ff_cache[k] = helper.inverse_dynamics(qd, dqd, ddqd)

    def initial_state(self) -> tuple[FloatArray, FloatArray]:
        q0, dq0, _ = self._trajectory.state(0.0)
        return q0, dq0

    def torque(self, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        qd, dqd, _ = self._trajectory.state(t)
        fv, fc, fo = self._friction
        ff = self._ff_cache[round(t / self._dt)] + fv * dqd + fc * np.sign(dqd) + fo
        return ff + self._kp * (qd - q) + self._kd * (dqd - v)

    def describe(self) -> dict[str, Any]:
        out = self._trajectory.describe()
        out["controller"] = {
            "law": "tau = ID_fixed_base(qd, dqd, ddqd) + friction(dqd) "
            "+ kp (qd - q) + kd (dqd - dq)",
            "kp": self._kp.tolist(),
            "kd": self._kd.tolist(),
        }
        return out


_Drive = _TorqueDrive | _TrajectoryDrive


def _make_drive(
    config: ScenarioConfig, names: tuple[str, ...], helper: Simulation, rng: np.random.Generator
) -> _Drive:
    kind = config.excitation
    if kind == "auto":
        kind = "table2" if config.urdf is None else "fourier"
    if kind == "fourier":
        trajectory = exc.fourier_in_limits(helper.lower, helper.upper, rng)
        return _TrajectoryDrive(trajectory, helper, config)
    if kind == "sinusoids":
        if not config.sinusoids:
            raise UsageError("--excitation sinusoids needs --sinusoids KEY=a,omega,b;...")
        source: exc.TorqueSinusoids | exc.TorqueMultisine = exc.sinusoids_by_suffix(
            names, exc.parse_sinusoids(config.sinusoids)
        )
    else:
        table2 = exc.sinusoids_by_suffix(names, exc.TABLE_II)
        source = table2 if kind == "table2" else exc.multisine_from_sinusoids(
            table2, rng, frequencies_hz=MULTISINE_FREQUENCIES_HZ
        )
    bias = source.torque(0.0)
    return _TorqueDrive(source, _equilibrium(helper, bias))


def _equilibrium(helper: Simulation, bias: FloatArray) -> FloatArray:
    """Posture q (J,) where gravity balances ``bias`` (Newton from q = 0, hanging legs)."""
    q = np.zeros_like(bias)
    eye = np.eye(q.size)
    for _ in range(50):
        residual = helper.gravity_torque(q) - bias
        if np.max(np.abs(residual)) < 1e-10:
            return q
        jac = np.column_stack(
            [(helper.gravity_torque(q + 1e-6 * e) - helper.gravity_torque(q - 1e-6 * e)) / 2e-6
             for e in eye]
        )
        try:
            q = q - np.linalg.solve(jac, residual)
        except np.linalg.LinAlgError as err:
            raise SimulationError(
                "no static equilibrium for the bias torques (singular gravity Jacobian); "
                "use --excitation fourier for this robot"
            ) from err
    raise SimulationError(
        "no static equilibrium for the bias torques after 50 Newton steps; the biases exceed "
        "what gravity can hold; use --excitation fourier or smaller biases"
    )


# ---------------------------------------------------------------------- helpers
def _check(config: ScenarioConfig) -> None:
    if config.scenario not in SCENARIOS:
        raise UsageError(f"unknown scenario {config.scenario!r}; expected one of {SCENARIOS}")
    if config.excitation not in EXCITATIONS:
        raise UsageError(f"unknown excitation {config.excitation!r}; expected one of {EXCITATIONS}")
    sensors.profile(config.profile)
    if not config.duration_s > 0 or not config.joint_rate_hz > 0 or not config.imu_rate_hz > 0:
        raise UsageError(
            f"duration and rates must be > 0; got {config.duration_s} s, "
            f"{config.joint_rate_hz} Hz, {config.imu_rate_hz} Hz"
        )
    ratio = config.joint_rate_hz / config.imu_rate_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise UsageError(
            f"IMU rate {config.imu_rate_hz} Hz must divide the joint rate {config.joint_rate_hz} "
            "Hz (the IMU samples every m-th simulation step)"
        )
    if config.duration_s * config.joint_rate_hz < 2:
        raise UsageError("the recording needs at least 2 samples; lengthen --duration")


def _load_urdf(path: Path | None) -> tuple[str, Path | None, str]:
    source = PAPER16_URDF if path is None else Path(path)
    try:
        text = source.read_text(encoding="utf-8")
    except OSError as err:
        raise UsageError(
            f"cannot read URDF {source}: {err.strerror}; pass an existing file"
        ) from err
    name = "paper16" if path is None else source.stem
    return text, source.parent, name


def _check_limits(
    names: tuple[str, ...], q: FloatArray, lower: FloatArray, upper: FloatArray
) -> None:
    limited = upper > lower
    low = np.min(q, axis=0)
    high = np.max(q, axis=0)
    hit = limited & ((low <= lower) | (high >= upper))
    bad = np.flatnonzero(hit).tolist()
    if bad:
        i = bad[0]
        raise SimulationError(
            f"joint {names[i]} reached its limit [{lower[i]:.3f}, {upper[i]:.3f}] rad "
            f"(range [{low[i]:.3f}, {high[i]:.3f}]); reduce the excitation or the duration"
        )


def _metadata(
    config: ScenarioConfig, model: RobotModel, robot: str, drive: dict[str, Any]
) -> dict[str, str]:
    friction = ["fv", "fc"] + (["fo"] if config.fo != 0.0 else [])
    excitation = {"scenario_drive": drive}
    if config.scenario == "shake":
        excitation["base_motion"] = config.shake.describe()
    return {
        schema.META_FORMAT_VERSION: schema.FORMAT_VERSION,
        schema.META_ROBOT: robot,
        schema.META_SCENARIO: config.scenario,
        schema.META_SEED: str(config.seed),
        schema.META_PROFILE: config.profile,
        schema.META_JOINT_RATE_HZ: repr(float(config.joint_rate_hz)),
        schema.META_IMU_RATE_HZ: repr(float(config.imu_rate_hz)),
        schema.META_DURATION_S: repr(float(config.duration_s)),
        schema.META_BASE_LINK: model.base_link,
        schema.META_IMU_LINK: model.imu_link or model.base_link,
        schema.META_LIMBS: json.dumps({limb.name: list(limb.joints) for limb in model.limbs}),
        schema.META_FEET: json.dumps({limb.name: limb.foot for limb in model.limbs}),
        schema.META_FRICTION_MODEL: json.dumps(friction),
        schema.META_EXCITATION: json.dumps(excitation),
        schema.META_RECORDER_VERSION: _recorder_version(),
        # PyBullet's semi-implicit Euler: q[k+1] = q[k] + dt·v[k+1], so every recorded velocity
        # (joints and gyro) is the backward difference of its position; the accelerations the
        # dynamics produce at sample k are the forward differences (v[k+1] − v[k]) / dt.
        schema.META_VELOCITY_CONVENTION: schema.VELOCITY_BACKWARD_DIFFERENCE,
    }


def _recorder_version() -> str:
    try:
        return _dist.version("legid")
    except _dist.PackageNotFoundError:  # running from a source tree that is not installed
        return "unknown"


def _rotation_rpy(rpy: FloatArray) -> FloatArray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


__all__ = [
    "EXCITATIONS",
    "PAPER16_URDF",
    "SCENARIOS",
    "ScenarioConfig",
    "ShakeMotion",
    "SimulationResult",
    "record",
    "simulate",
]
