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

import dataclasses
import json
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from importlib import metadata as _dist
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from legid import schema
from legid.errors import SimulationError, UsageError
from legid.mesh_paths import search_paths_from_environment
from legid.model import RobotModel
from legid.recording import ImuSamples, JointSamples, PoseSamples, WrenchSamples
from recorder import sensors
from recorder.attached import AttachedRun
from recorder.blocks import JointFriction, StepBlock
from recorder.contacts import LimbContacts
from recorder.gait import TrotParameters, parse_stand_pose
from recorder.joint_friction import (
    MAX_SUBSTEPS,
    coulomb_kick,
    needs_stiction,
    scaled_friction,
    substeps,
)
from recorder.sim import Simulation
from recorder.stability import StabilityMonitor
from recorder.trot_control import TrotController
from recorder.truth import true_parameters, truth_record
from recorder.urdf_prep import prepare_urdf

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]

PAPER16_URDF = Path(__file__).resolve().parent / "robots" / "paper16.urdf"
SCENARIOS = ("hang", "shake", "trot")
EXCITATIONS = ("auto", "table2", "sinusoids", "multisine", "fourier", "file")
COULOMB_MODELS = ("auto", "stiction", "explicit")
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
            ``table2``, ``sinusoids`` (with ``sinusoids``), ``multisine``, ``fourier``, or
            ``file`` (with ``excitation_file``).
        sinusoids: ``"KEY=a,omega,b;..."`` for ``excitation="sinusoids"``.
        excitation_file: a ``legid-excite`` trajectory (CSV or MCAP) played by computed-torque
            tracking within the URDF's effort limits, for ``excitation="file"``.
        urdf: robot description file; None for the embedded paper16.
        fv, fc, fo: friction on every joint [N·m·s/rad, N·m, N·m]; ``fv``/``fc`` None: 1 for
            paper16, scaled to the robot's size otherwise (``recorder.joint_friction``).
        coulomb: ``stiction`` (velocity motors bounded by fc: a joint at rest sticks),
            ``explicit`` (the torque −fc·sgn(q̇), the analyzer's model; chatters on light
            joints) or ``auto`` (explicit unless it would chatter,
            ``recorder.joint_friction.needs_stiction``).
        substeps: simulator steps per joint sample (0: as many as viscous friction needs).
        mesh_paths: extra folders to find ``package://`` and relative meshes in.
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
    excitation_file: Path | None = None
    urdf: Path | None = None
    fv: float | None = None
    fc: float | None = None
    fo: float = 0.0
    coulomb: str = "auto"
    substeps: int = 0
    mesh_paths: tuple[Path, ...] = ()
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
        warnings: meshes not found (one line each).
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
    warnings: tuple[str, ...] = ()


Progress = Callable[[int, int], None]
BLOCK_SAMPLES = 1000  # samples simulated, measured and written at a time


@dataclass(frozen=True)
class RecordingSummary:
    """What :func:`record` wrote: ``path``, ``samples`` (joint samples), ``joints`` (names),
    ``friction`` (as applied) and ``warnings`` (meshes not found)."""

    path: Path
    samples: int
    joints: tuple[str, ...]
    friction: JointFriction
    warnings: tuple[str, ...]


@dataclass(frozen=True)
class _Measured:
    """One block after the sensors: the truth and the messages of samples k0 .. k0 + m − 1."""

    block: StepBlock
    imu_truth: sensors.ImuTruth
    joints: JointSamples
    imu: ImuSamples
    commanded: JointSamples
    base_pose: PoseSamples
    contacts: dict[str, WrenchSamples]


class _Plan:
    """Everything a run needs, set up before the first step (URDF, model, friction, drive)."""

    def __init__(self, config: ScenarioConfig) -> None:
        _check(config)
        self.config = config
        urdf_text, urdf_dir, self.robot_name = _load_urdf(config.urdf)
        self.urdf = urdf_text
        paths = (*config.mesh_paths, *search_paths_from_environment())
        prepared = prepare_urdf(urdf_text, urdf_dir, paths)
        self.warnings = prepared.warnings
        self.model = RobotModel.from_urdf(prepared.text)
        self.dt = 1.0 / config.joint_rate_hz
        self.n = round(config.duration_s * config.joint_rate_hz)
        self.stride = round(config.joint_rate_hz / config.imu_rate_hz)
        self.friction = _joint_friction(config, urdf_text, urdf_dir, paths, self.dt)
        rng = np.random.default_rng(config.seed)
        self.run: AttachedRun | _TrotRun
        if config.scenario == "trot":
            self.run = _TrotRun(config, self.model, urdf_text, urdf_dir, paths, self.n, self.dt,
                                self.friction)
        else:
            self.run = AttachedRun(config, urdf_text, urdf_dir, paths, self.n, self.dt, rng,
                                   self.friction)
        names = self.run.names
        f = self.friction
        self.parameters = true_parameters(self.model, names, fv=f.fv, fc=f.fc, fo=f.fo)
        self.metadata = _metadata(config, self.model, self.robot_name, self.run.drive, f)
        self.monitor = StabilityMonitor(
            names, self.dt, f.fv, np.zeros_like(f.fc) if f.stiction else f.fc, f.fo,
            commanded_speed=self.run.commanded_speed, coulomb_kick=f.coulomb_kick,
            advice=_stability_advice(config, f),
        )
        self.sensors = sensors.SensorStream(
            sensors.profile(config.profile), config.seed, self.dt, config.imu_rate_hz)

    def measured(self, progress: Progress | None) -> Iterator[_Measured]:
        """Simulate and measure, block by block (checks limits and stability on each)."""
        model, names, dt = self.model, self.run.names, self.dt
        imu_link = model.imu_link or model.base_link
        step_ns = round(dt * 1e9)
        for block in self.run.blocks(BLOCK_SAMPLES):
            m = block.size
            _check_limits(names, block.q, self.run.lower, self.run.upper)
            self.monitor.check(block.k0, block.q, block.dq, block.tau)
            truth = sensors.ideal_imu(
                block.states, dt, imu_position_in_base=model.imu_position_in_base,
                base_from_imu=model.imu_rotation_in_base,
            )
            t_ns = np.arange(block.k0, block.k0 + m, dtype=np.int64) * step_ns
            q_m, dq_m, tau_m = self.sensors.joints(block.q[:m], block.dq[:m], block.tau)
            rows = np.flatnonzero((np.arange(block.k0, block.k0 + m) % self.stride) == 0)
            gyro, accel = self.sensors.imu(truth.omega[rows], truth.specific_force[rows])
            states = block.states
            yield _Measured(
                block, truth,
                JointSamples(t_ns, names, q_m, dq_m, tau_m),
                ImuSamples(t_ns[rows], imu_link, truth.orientation_xyzw[rows], gyro, accel),
                JointSamples(t_ns, names, block.q[:m].copy(), block.dq[:m].copy(),
                             block.tau.copy()),
                PoseSamples(t_ns, "world", model.base_link, states.position[:m].copy(),
                            states.rotation_xyzw[:m].copy()),
                {foot: WrenchSamples(t_ns, "world", force, torque)
                 for foot, (force, torque) in block.contacts.items()},
            )
            if progress is not None:
                progress(block.k0 + m, self.n)

    def close(self) -> None:
        self.run.close()


def simulate(config: ScenarioConfig, *, progress: Progress | None = None) -> SimulationResult:
    """Run the scenario and apply the sensor profile (no file I/O besides reading the URDF).

    The whole recording is kept in memory; :func:`record` streams it to a file instead.

    Raises:
        UsageError: inconsistent configuration. ModelError: unusable URDF.
        SimulationError: the motion left the joint limits, the simulation is unstable, or it
            failed.
    """
    plan = _Plan(config)
    try:
        pieces = list(plan.measured(progress))
    finally:
        plan.close()
    dt = plan.dt

    def cat(get: Callable[[_Measured], FloatArray]) -> FloatArray:
        return np.concatenate([get(p) for p in pieces])

    return SimulationResult(
        joints=_join([p.joints for p in pieces]), imu=_join([p.imu for p in pieces]),
        commanded=_join([p.commanded for p in pieces]),
        base_pose=_join([p.base_pose for p in pieces]),
        q=cat(lambda p: p.block.q[:-1]), dq=cat(lambda p: p.block.dq[:-1]),
        ddq=cat(lambda p: np.diff(p.block.dq, axis=0) / dt), tau=cat(lambda p: p.block.tau),
        omega=cat(lambda p: p.imu_truth.omega), omega_dot=cat(lambda p: p.imu_truth.omega_dot),
        specific_force=cat(lambda p: p.imu_truth.specific_force),
        prescribed_position=cat(lambda p: p.block.target_position),
        prescribed_rotation=cat(lambda p: p.block.target_rotation),
        urdf=plan.urdf, metadata=plan.metadata, truth=truth_record(plan.parameters),
        parameters=plan.parameters, warnings=plan.warnings,
        contacts={foot: _join([p.contacts[foot] for p in pieces]) for foot in pieces[0].contacts},
    )


_Samples = TypeVar("_Samples", JointSamples, ImuSamples, PoseSamples, WrenchSamples)


def _join(parts: Sequence[_Samples]) -> _Samples:
    """One samples record of consecutive blocks (array fields joined, the others the first's)."""
    first = parts[0]
    values = {}
    for f in dataclasses.fields(first):
        value = getattr(first, f.name)
        if isinstance(value, np.ndarray):
            value = np.concatenate([getattr(p, f.name) for p in parts])
        values[f.name] = value
    return type(first)(**values)


def record(
    config: ScenarioConfig,
    out: str | Path,
    *,
    force: bool = False,
    progress: Progress | None = None,
    warn: Callable[[str], None] | None = None,
) -> RecordingSummary:
    """Simulate and write the MCAP log ``out`` as the simulation runs (memory bounded; refused
    if it exists, unless ``force``). A failure leaves no file.

    Raises:
        UsageError: the target exists, or the configuration is inconsistent.
        ModelError, SimulationError, RecordingError: see :func:`simulate`; the file failed.
    """
    from recorder.mcap_writer import McapStream

    target = Path(out)
    if target.exists() and not force:
        raise UsageError(f"{target} already exists; choose another --out or pass --force")
    plan = _Plan(config)
    if warn is not None:
        for line in plan.warnings:
            warn(line)
    commanded = not sensors.profile(config.profile).is_ideal
    try:
        with McapStream(target, urdf=plan.urdf, force=force) as stream:
            for piece in plan.measured(progress):
                stream.add(joints=piece.joints, imu=piece.imu, contacts=piece.contacts or None,
                           commanded=piece.commanded if commanded else None,
                           base_pose=piece.base_pose)
            stream.finish(plan.metadata, truth_record(plan.parameters))
    finally:
        plan.close()
    return RecordingSummary(target, plan.n, plan.run.names, plan.friction, plan.warnings)


def _joint_friction(
    config: ScenarioConfig, urdf_text: str, urdf_dir: Path | None, paths: Sequence[Path],
    dt: float,
) -> JointFriction:
    """The friction of the run: the configured values, or defaults scaled to the robot."""
    with Simulation(urdf_text, dt=dt, fixed_base=True, urdf_dir=urdf_dir,
                    mesh_paths=paths) as helper:
        j = len(helper.joint_names)
        mass_matrix = helper.mass_matrix(np.zeros(j)) if j else np.zeros((0, 0))
        moving = helper.moving_mass()
    if config.urdf is None:
        fv_default, fc_default = 1.0, 1.0  # the paper's values for paper16
    else:
        fv_default, fc_default = scaled_friction(np.diag(mass_matrix), moving)
    fv = fv_default if config.fv is None else config.fv
    fc = fc_default if config.fc is None else config.fc
    steps = config.substeps if config.substeps else substeps(mass_matrix, fv, dt)
    kick = coulomb_kick(mass_matrix, np.full(j, fc), dt / steps)
    stiction = (config.coulomb == "stiction"
                or (config.coulomb == "auto" and needs_stiction(kick)))
    return JointFriction(np.full(j, fv), np.full(j, fc), np.full(j, config.fo),
                         stiction=stiction, substeps=steps,
                         coulomb_kick=np.zeros(j) if stiction else kick)


def _stability_advice(config: ScenarioConfig, f: JointFriction) -> str:
    fv = float(f.fv[0]) if len(f.fv) else 0.0
    fc = float(f.fc[0]) if len(f.fc) else 0.0
    advice = (f"lower --fv/--fc (now {fv:g} N·m·s/rad, {fc:g} N·m; leave them unset for "
              "defaults scaled to the robot)")
    if not f.stiction:
        advice += ", use --coulomb stiction"
    if config.substeps:
        advice += f", leave --substeps ({config.substeps}) automatic"
    return advice + " or raise --joint-rate"


class _TrotRun:
    """``trot``: the floating robot on flat ground, driven by :class:`TrotController`."""

    def __init__(
        self,
        config: ScenarioConfig,
        model: RobotModel,
        urdf_text: str,
        urdf_dir: Path | None,
        mesh_paths: Sequence[Path],
        n: int,
        dt: float,
        friction: JointFriction,
    ) -> None:
        self._config, self._model = config, model
        self._urdf = (urdf_text, urdf_dir, tuple(mesh_paths))
        self._n, self._dt, self._friction = n, dt, friction
        with Simulation(urdf_text, dt=dt, fixed_base=False, base_position=(0.0, 0.0, 10.0),
                        urdf_dir=urdf_dir, mesh_paths=mesh_paths) as probe:
            self.names = probe.joint_names
            mass = probe.total_mass()
            self.lower, self.upper = probe.lower, probe.upper
        f = friction
        stand = parse_stand_pose(config.stand_pose, self.names) if config.stand_pose else None
        scalar = (float(f.fv[0]), float(f.fc[0]), float(f.fo[0])) if len(f.fv) else (0.0,) * 3
        self._controller = TrotController(
            model, self.names, total_mass=mass, lower=self.lower, upper=self.upper, dt=dt,
            friction=scalar, parameters=config.trot, stand_pose=stand,
        )
        self.drive: dict[str, Any] = self._controller.describe()
        self.drive["contacts"] = (
            "ground wrench on every link of each limb, summed per limb, in the world frame, "
            "torque about the foot link origin; sample k is the contact during step k → k + 1"
            + (" (the mean over its sub-steps)" if friction.substeps > 1 else ""))
        self.commanded_speed: FloatArray | None = None

    def blocks(self, size: int) -> Iterator[StepBlock]:
        config, controller, (text, folder, paths) = self._config, self._controller, self._urdf
        n, dt, f = self._n, self._dt, self._friction
        explicit_fc = None if f.stiction else f.fc
        origin = np.array([0.0, 0.0, controller.height + GROUND_CLEARANCE_M])
        j = len(self.names)
        with Simulation(text, dt=dt / f.substeps, fixed_base=False, base_position=origin,
                        urdf_dir=folder, mesh_paths=paths) as sim:
            sim.add_ground(lateral_friction=config.trot.foot_friction)
            probe = LimbContacts(sim, self._model.limbs, 0)
            for foot in probe.force:
                for link in probe.links_of(foot):
                    sim.set_link_friction(link, config.trot.foot_friction)
            sim.reset_joints(controller.q_stand)
            if f.stiction:
                sim.set_coulomb(f.fc)
            q_prev, dq_prev = sim.joint_state()
            row_prev = sim.base_sample()
            for k0 in range(0, n, size):
                m = min(size, n - k0)
                q, dq, tau = np.empty((m + 1, j)), np.empty((m + 1, j)), np.empty((m, j))
                rows = np.empty((m + 1, 13))
                contacts = LimbContacts(sim, self._model.limbs, m)
                q[0], dq[0], rows[0] = q_prev, dq_prev, row_prev
                for i in range(m):
                    k = k0 + i
                    position, rotation, velocity, omega = sim.base_link_state(rows[i])
                    if position[2] < FALLEN_HEIGHT_FRACTION * controller.height:
                        raise SimulationError(
                            f"the robot fell at t = {k * dt:.2f} s (base at {position[2]:.3f} "
                            f"m, standing height {controller.height:.3f} m); try a slower "
                            "--trot-speed, a longer --trot-period or another --stand-pose"
                        )
                    tau[i] = controller.torque(k * dt, q[i], dq[i], position, rotation, velocity,
                                               omega)
                    v = dq[i]
                    for s in range(f.substeps):
                        if s:
                            v = sim.joint_state()[1]
                        if explicit_fc is None:
                            sim.step(tau[i] - f.fv * v - f.fo)
                        else:
                            sim.step(tau[i] - f.fv * v - explicit_fc * np.sign(v) - f.fo)
                        contacts.record(i)  # summed over the sub-steps
                    q[i + 1], dq[i + 1] = sim.joint_state()
                    rows[i + 1] = sim.base_sample()
                wrenches = contacts.wrenches()
                if f.substeps > 1:
                    wrenches = {foot: (force / f.substeps, torque / f.substeps)
                                for foot, (force, torque) in wrenches.items()}
                q_prev, dq_prev, row_prev = q[m], dq[m], rows[m]
                states = sim.base_states(rows)
                yield StepBlock(k0, q, dq, tau, states, states.position[:m].copy(),
                                states.world_from_base[:m].copy(), wrenches)

    def close(self) -> None:
        """Nothing to release (the simulation lives inside :meth:`blocks`)."""


# ---------------------------------------------------------------------- helpers
def _check(config: ScenarioConfig) -> None:
    if config.scenario not in SCENARIOS:
        raise UsageError(f"unknown scenario {config.scenario!r}; expected one of {SCENARIOS}")
    if config.excitation not in EXCITATIONS:
        raise UsageError(f"unknown excitation {config.excitation!r}; expected one of {EXCITATIONS}")
    if config.excitation == "file" and config.scenario == "trot":
        raise UsageError("a trajectory file plays on the attached body only; use --scenario hang "
                         "or shake with --excitation FILE")
    sensors.profile(config.profile)
    _check_numbers(config)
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


def _check_numbers(config: ScenarioConfig) -> None:
    """Finite durations, rates and friction; non-negative friction coefficients."""
    values = {"--duration": config.duration_s, "--joint-rate": config.joint_rate_hz,
              "--imu-rate": config.imu_rate_hz, "--fo": config.fo}
    for flag, value in values.items():
        if not np.isfinite(value):
            raise UsageError(f"{flag} must be a finite number, got {value}")
    for flag, friction in (("--fv", config.fv), ("--fc", config.fc)):
        if friction is not None and not (np.isfinite(friction) and friction >= 0.0):
            raise UsageError(f"{flag} must be a finite number >= 0, got {friction}; friction "
                             "takes energy out (leave it unset for a default scaled to the robot)")
    if config.coulomb not in COULOMB_MODELS:
        raise UsageError(f"unknown Coulomb model {config.coulomb!r}; expected one of "
                         f"{COULOMB_MODELS}")
    if not 0 <= config.substeps <= MAX_SUBSTEPS:
        raise UsageError(f"--substeps must be 0 (automatic) to {MAX_SUBSTEPS}, got "
                         f"{config.substeps}")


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
    config: ScenarioConfig, model: RobotModel, robot: str, drive: dict[str, Any],
    joint_friction: JointFriction,
) -> dict[str, str]:
    friction = ["fv", "fc"] + (["fo"] if config.fo != 0.0 else [])
    excitation: dict[str, Any] = {"scenario_drive": drive}
    if joint_friction.stiction or joint_friction.substeps != 1:
        # absent: explicit Coulomb friction, one simulator step per sample (the former model)
        excitation["joint_friction"] = joint_friction.describe()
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
        # The IMU's constant residual biases (1σ per axis: gyro [rad/s], accelerometer [m/s²])
        # that the sensor profile draws: the analyzer puts them in the standard errors.
        schema.META_IMU_BIAS_STD: json.dumps([sensors.profile(config.profile).gyro_bias,
                                              sensors.profile(config.profile).accel_bias]),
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
    "COULOMB_MODELS",
    "EXCITATIONS",
    "PAPER16_URDF",
    "SCENARIOS",
    "RecordingSummary",
    "ScenarioConfig",
    "ShakeMotion",
    "SimulationResult",
    "record",
    "simulate",
]
