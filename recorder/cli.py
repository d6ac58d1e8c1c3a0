"""``legid-record``: simulate a scenario and write a ROS 2 MCAP log with ground truth.

Exit codes: 0 success, 1 the simulation or the file failed, 2 bad usage. Errors are one line
on stderr (add ``--debug`` for the traceback).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from legid.command_errors import run_guarded
from legid.errors import UsageError
from recorder.gait import TrotParameters
from recorder.scenarios import (
    COULOMB_MODELS,
    EXCITATIONS,
    SCENARIOS,
    ScenarioConfig,
    ShakeMotion,
    record,
)
from recorder.sensors import PROFILES

_DESCRIPTION = "Simulate a legged robot in PyBullet and write a ROS 2 MCAP log with its truth."


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of printing usage and exiting."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message}; see legid-record --help")


def _floats3(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected X,Y,Z numbers, got {text!r}") from err
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected 3 comma-separated numbers, got {text!r}")
    return (values[0], values[1], values[2])


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser."""
    parser = _Parser(prog="legid-record", description=_DESCRIPTION)
    parser.add_argument("--scenario", choices=SCENARIOS, default="hang",
                        help="hang: body welded, feet free (paper §4); shake: body follows a "
                        "prescribed 6-DoF motion; trot: the robot stands on flat ground and "
                        "trots (default: hang)")
    parser.add_argument("--profile", choices=sorted(PROFILES), default=None,
                        help="sensor profile (default: realistic for trot, ideal otherwise); "
                        "see docs/sensors.md")
    parser.add_argument("--seed", type=int, default=1, help="random seed (default: 1)")
    parser.add_argument("--duration", type=float, default=None,
                        help="[s] (default: 4, or the length of an --excitation FILE)")
    parser.add_argument("--joint-rate", type=float, default=1000.0,
                        help="[Hz] joint rate = simulation rate (default: 1000)")
    parser.add_argument("--imu-rate", type=float, default=1000.0,
                        help="[Hz] IMU rate, must divide the joint rate (default: 1000)")
    parser.add_argument("--excitation", default="auto", metavar="KIND|FILE",
                        help=f"one of {', '.join(e for e in EXCITATIONS if e != 'file')} or a "
                        "legid-excite trajectory FILE (.csv/.mcap) played by position tracking; "
                        "auto: Table II torques for paper16, Fourier trajectories for --urdf "
                        "robots (default: auto)")
    parser.add_argument("--sinusoids", metavar="KEY=a,w,b;...",
                        help="torques a*sin(w t)+b per joint name or suffix, for "
                        "--excitation sinusoids, e.g. 'HAA=6,3.1416,0;HFE=6,3.1416,7.5;...'")
    parser.add_argument("--urdf", type=Path, help="record this robot instead of paper16")
    parser.add_argument("--fv", type=float, default=None,
                        help="[N·m·s/rad] viscous friction on every joint (default: 1 for "
                        "paper16, scaled to the robot's size for --urdf robots)")
    parser.add_argument("--fc", type=float, default=None,
                        help="[N·m] Coulomb friction on every joint (default: 1 for paper16, "
                        "scaled to the robot's size for --urdf robots)")
    parser.add_argument("--fo", type=float, default=0.0,
                        help="[N·m] friction offset on every joint (default: 0)")
    parser.add_argument("--coulomb", choices=COULOMB_MODELS, default="auto",
                        help="stiction: Coulomb friction as velocity motors bounded by --fc, a "
                        "joint at rest sticks; explicit: the torque -fc*sgn(dq) of the "
                        "analyzer's model, which chatters on light joints; auto: explicit "
                        "unless it would chatter (default: auto)")
    parser.add_argument("--substeps", type=int, default=0,
                        help="simulator steps per joint sample (default: 0, as many as the "
                        "viscous friction needs to stay stable)")
    parser.add_argument("--mesh-path", type=Path, action="append", default=[], metavar="DIR",
                        help="folder to find package:// and relative meshes in (repeatable; "
                        "ROS_PACKAGE_PATH and AMENT_PREFIX_PATH are searched too)")
    parser.add_argument("--shake-translation", type=_floats3, metavar="X,Y,Z",
                        help="[m] shake amplitudes (default: 0.02,0.02,0.03)")
    parser.add_argument("--shake-translation-hz", type=_floats3, metavar="X,Y,Z",
                        help="[Hz] (default: 0.7,0.9,1.1)")
    parser.add_argument("--shake-rotation", type=_floats3, metavar="R,P,Y",
                        help="[rad] roll, pitch, yaw amplitudes (default: 0.05,0.06,0.04)")
    parser.add_argument("--shake-rotation-hz", type=_floats3, metavar="R,P,Y",
                        help="[Hz] (default: 0.6,0.8,0.5)")
    trot = TrotParameters()
    parser.add_argument("--trot-period", type=float, default=trot.period_s,
                        help="[s] gait cycle of trot (default: 1.65·√(L/g), L the leg length)")
    parser.add_argument("--trot-duty", type=float, default=trot.duty,
                        help=f"stance share of the cycle, in (0.5, 1) (default: {trot.duty})")
    parser.add_argument("--trot-speed", type=float, default=trot.speed_m_s,
                        help="[m/s] forward speed (default: 0.085·√(g·L))")
    parser.add_argument("--trot-step-height", type=float, default=trot.step_height_m,
                        help="[m] swing lift (default: 0.07·L)")
    parser.add_argument("--stand-time", type=float, default=trot.stand_s,
                        help=f"[s] standing before the gait starts (default: {trot.stand_s})")
    parser.add_argument("--stand-height", type=float, default=trot.height_fraction,
                        help="first standing depth tried, as a share of the leg length L "
                        f"(default: {trot.height_fraction})")
    parser.add_argument("--stand-pose", metavar="KEY=rad;...",
                        help="standing angles per joint name or suffix, fixed instead of found "
                        "by inverse kinematics, e.g. 'KFE=-1.2;AFE=0.9'")
    parser.add_argument("--out", type=Path, required=True, help="the .mcap file to write")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    return parser


def _config(args: argparse.Namespace) -> ScenarioConfig:
    default = ShakeMotion()
    shake = ShakeMotion(
        translation_m=args.shake_translation or default.translation_m,
        translation_hz=args.shake_translation_hz or default.translation_hz,
        rotation_rad=args.shake_rotation or default.rotation_rad,
        rotation_hz=args.shake_rotation_hz or default.rotation_hz,
    )
    trot = TrotParameters(
        period_s=args.trot_period, duty=args.trot_duty, speed_m_s=args.trot_speed,
        step_height_m=args.trot_step_height, stand_s=args.stand_time,
        height_fraction=args.stand_height,
    )
    trot.validate()
    profile = args.profile or ("realistic" if args.scenario == "trot" else "ideal")
    kind, excitation_file = _excitation(args.excitation)
    duration = args.duration if args.duration is not None else (
        _file_duration(excitation_file) if excitation_file is not None else 4.0)
    return ScenarioConfig(
        scenario=args.scenario, profile=profile, seed=args.seed,
        duration_s=duration, joint_rate_hz=args.joint_rate, imu_rate_hz=args.imu_rate,
        excitation=kind, excitation_file=excitation_file, sinusoids=args.sinusoids,
        urdf=args.urdf,
        fv=args.fv, fc=args.fc, fo=args.fo, coulomb=args.coulomb, substeps=args.substeps,
        mesh_paths=tuple(args.mesh_path), shake=shake, trot=trot, stand_pose=args.stand_pose,
    )


def _excitation(value: str) -> tuple[str, Path | None]:
    """(kind, file): a name of EXCITATIONS, or a trajectory file path."""
    if value in EXCITATIONS and value != "file":
        return value, None
    path = Path(value)
    if not path.is_file():
        raise UsageError(f"--excitation {value!r} is neither one of "
                         f"{', '.join(e for e in EXCITATIONS if e != 'file')} nor an existing "
                         "trajectory file; give a kind or a legid-excite .csv/.mcap")
    return "file", path


def _file_duration(path: Path) -> float:
    from legid.excitation.trajectory_file import read_trajectory

    t = read_trajectory(path).t_s
    return float(2.0 * t[-1] - t[-2])  # the last sample plus one interval


class _ProgressBar:
    """A one-line progress bar on stderr, shown only on a terminal and for runs over 1 s."""

    def __init__(self, enabled: bool) -> None:
        self._enabled = enabled and sys.stderr.isatty()
        self._start = time.monotonic()

    def __call__(self, done: int, total: int) -> None:
        if not self._enabled or time.monotonic() - self._start < 1.0:
            return
        width = 30
        filled = int(width * done / max(total, 1))
        sys.stderr.write(f"\rsimulating [{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()


#: Bytes of log per joint sample and joint, measured on paper16's shipped recordings (zstd):
#: 15 with ideal sensors (0.96 MB for 4 s × 16 joints), 33 with noisy ones (2.1 MB).
_BYTES_PER_JOINT_SAMPLE = {True: 15.0, False: 33.0}
_LONG_RECORDING_S = 600.0  # [s] longer recordings get a note with their estimated size


def _warn(message: str) -> None:
    print(f"legid-record: warning: {message}", file=sys.stderr)


def _check_size(config: ScenarioConfig, out: Path) -> None:
    """Note the estimated size of a long recording; refuse one the disk cannot hold."""
    import math
    import shutil

    from recorder.sensors import profile

    if not math.isfinite(config.duration_s) or config.duration_s < _LONG_RECORDING_S:
        return
    joints = 16 if config.urdf is None else 12  # a typical legged robot; an estimate only
    per_second = (config.joint_rate_hz * joints
                  * _BYTES_PER_JOINT_SAMPLE[profile(config.profile).is_ideal])
    size = per_second * config.duration_s
    folder = out.parent if str(out.parent) else Path(".")
    try:
        free = shutil.disk_usage(folder if folder.exists() else Path(".")).free
    except OSError:
        free = None
    if free is not None and size > free:
        raise UsageError(f"a {config.duration_s:g} s recording needs about {size / 1e9:.1f} GB "
                         f"and {folder} has {free / 1e9:.1f} GB free; shorten --duration")
    print(f"legid-record: note: {config.duration_s:g} s of log, about {size / 1e9:.2g} GB "
          f"({per_second / 1e6:.2g} MB per second of log); memory stays bounded",
          file=sys.stderr)


class _TerminatedError(Exception):
    """SIGTERM arrived (``timeout``, CI runners): unwind so that no partial file is left."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise _TerminatedError


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    import signal

    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _main(argv, debug)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _main(argv: Sequence[str] | None, debug: bool) -> int:
    def body() -> int:
        try:
            parser = build_parser()
            args = parser.parse_args(argv)
            config = _config(args)
            out: Path = args.out
            if out.exists() and not args.force:
                raise UsageError(f"{out} already exists; choose another --out or pass --force")
            _check_size(config, out)
            result = record(config, out, force=args.force, progress=_ProgressBar(not args.quiet),
                            warn=_warn)
        except _TerminatedError:
            print("legid-record: terminated; no file written", file=sys.stderr)
            return 143
        print(f"wrote {out} ({result.samples} joint samples, {len(result.joints)} joints, "
              f"scenario {config.scenario}, profile {config.profile}, seed {config.seed})")
        return 0

    return run_guarded("legid-record", body, debug=debug)


if __name__ == "__main__":
    raise SystemExit(main())
