"""What defines a recording: the scenario, its robot and options (``ScenarioConfig``), the
``shake`` body motion, and the checks that refuse an inconsistent configuration before any work.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid.errors import UsageError
from recorder import sensors
from recorder.gait import TrotParameters
from recorder.joint_friction import MAX_SUBSTEPS
from recorder.rotations import rpy_to_matrix

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]

PAPER16_URDF = Path(__file__).resolve().parent / "robots" / "paper16.urdf"
SCENARIOS = ("hang", "shake", "trot")
EXCITATIONS = ("auto", "table2", "sinusoids", "multisine", "fourier", "file")
COULOMB_MODELS = ("auto", "stiction", "explicit")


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
        return p, rpy_to_matrix(rpy)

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


def check_config(config: ScenarioConfig) -> None:
    if config.scenario not in SCENARIOS:
        raise UsageError(f"unknown scenario {config.scenario!r}; expected one of {SCENARIOS}")
    if config.excitation not in EXCITATIONS:
        raise UsageError(f"unknown excitation {config.excitation!r}; expected one of {EXCITATIONS}")
    if config.excitation == "file" and config.scenario == "trot":
        raise UsageError("a trajectory file plays on the attached body only; use --scenario hang "
                         "or shake with --excitation FILE")
    sensors.profile(config.profile)
    check_numbers(config)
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


def check_numbers(config: ScenarioConfig) -> None:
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


def load_urdf(path: Path | None) -> tuple[str, Path | None, str]:
    source = PAPER16_URDF if path is None else Path(path)
    try:
        text = source.read_text(encoding="utf-8")
    except OSError as err:
        raise UsageError(
            f"cannot read URDF {source}: {err.strerror}; pass an existing file"
        ) from err
    name = "paper16" if path is None else source.stem
    return text, source.parent, name


__all__ = [
    "COULOMB_MODELS",
    "EXCITATIONS",
    "PAPER16_URDF",
    "SCENARIOS",
    "ScenarioConfig",
    "ShakeMotion",
    "check_config",
    "load_urdf",
]
