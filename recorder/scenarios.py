"""Scenarios ``hang``, ``shake`` and ``trot``: simulate, measure and describe a recording.

``hang`` (paper §4): the body is lifted and welded to the world, the feet hang free, every joint
is driven by its excitation. ``shake``: the same, but the body follows a prescribed smooth 6-DoF
motion (a floating base held by a fixed constraint whose target moves every step), the case in
which IMU decoupling matters (``recorder.attached``). ``trot``: the floating robot stands on a
ground plane and trots (``recorder.trot_run``); the ground's wrench on every foot is recorded as
``/contacts/<foot>``. The IMU is always computed from the body's actual simulated motion.
This module runs a scenario block by block, applies the sensors and keeps (:func:`simulate`) or
streams (:func:`record`) the log; the configuration is ``recorder.config``.

Per step k (``dt = 1 / joint_rate_hz``): read (q_k, v_k), choose the motor torque τ_k, apply the
net torque ``τ_k − fv·v_k − fc·sgn(v_k) − fo``, step. ``effort`` records τ_k, the torque the
analyzer models as ``H·δ + fv q̇ + fc sgn(q̇) + fo``; ``ddq[k] = (v[k+1] − v[k]) / dt`` is the
forward dynamics at step k exactly (semi-implicit Euler).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from legid.errors import SimulationError, UsageError
from legid.mesh_paths import search_paths_from_environment
from legid.model import RobotModel
from legid.recording import ImuSamples, JointSamples, PoseSamples, WrenchSamples
from recorder import sensors
from recorder.attached import AttachedRun
from recorder.blocks import JointFriction, StepBlock
from recorder.config import (
    COULOMB_MODELS,
    EXCITATIONS,
    PAPER16_URDF,
    SCENARIOS,
    ScenarioConfig,
    ShakeMotion,
    check_config,
    load_urdf,
)
from recorder.friction_setup import run_friction, stability_advice
from recorder.log_metadata import log_metadata
from recorder.stability import StabilityMonitor
from recorder.trot_run import TrotRun
from recorder.truth import true_parameters, truth_record
from recorder.urdf_prep import prepare_urdf

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SimulationResult:
    """A simulated recording and its exact truth.

    Attributes:
        joints: measured joint states (after the sensor profile); effort = measured τ_motor.
        imu: measured IMU samples (after the sensor profile).
        commanded: the drives' commanded motor torques (τ_motor without the profile's actuator
            noise), with the exact q and q̇.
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
        check_config(config)
        self.config = config
        urdf_text, urdf_dir, self.robot_name = load_urdf(config.urdf)
        self.urdf = urdf_text
        paths = (*config.mesh_paths, *search_paths_from_environment())
        prepared = prepare_urdf(urdf_text, urdf_dir, paths)
        self.warnings = prepared.warnings
        self.model = RobotModel.from_urdf(prepared.text)
        self.dt = 1.0 / config.joint_rate_hz
        self.n = round(config.duration_s * config.joint_rate_hz)
        self.stride = round(config.joint_rate_hz / config.imu_rate_hz)
        self.friction = run_friction(config, urdf_text, urdf_dir, paths, self.dt)
        rng = np.random.default_rng(config.seed)
        self.run: AttachedRun | TrotRun
        if config.scenario == "trot":
            self.run = TrotRun(config, self.model, urdf_text, urdf_dir, paths, self.n, self.dt,
                                self.friction)
        else:
            self.run = AttachedRun(config, urdf_text, urdf_dir, paths, self.n, self.dt, rng,
                                   self.friction)
        names = self.run.names
        f = self.friction
        self.parameters = true_parameters(self.model, names, fv=f.fv, fc=f.fc, fo=f.fo)
        self.metadata = log_metadata(config, self.model, self.robot_name, self.run.drive, f)
        self.monitor = StabilityMonitor(
            names, self.dt, f.fv, np.zeros_like(f.fc) if f.stiction else f.fc, f.fo,
            commanded_speed=self.run.commanded_speed, coulomb_kick=f.coulomb_kick,
            advice=stability_advice(config, f),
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
                             (block.tau if block.command is None else block.command).copy()),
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
        urdf=plan.urdf, metadata=plan.metadata,
        truth=truth_record(plan.parameters, plan.sensors.accel_bias),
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
            stream.finish(plan.metadata, truth_record(plan.parameters, plan.sensors.accel_bias))
    finally:
        plan.close()
    return RecordingSummary(target, plan.n, plan.run.names, plan.friction, plan.warnings)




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
