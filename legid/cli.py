"""``legid-analyze LOG``: identify every limb's base parameters and report them.

The command line parses its arguments into :class:`~legid.options.AnalysisOptions` and an
:class:`~legid.command.OutputRequest`, calls :func:`legid.command.analyze_log`, prints, and maps
errors to exit codes: 0 success, 1 bad data (the log, the URDF, the identification), 2 bad
usage. Only this module names flags: library messages name options by their Python names in
backticks (`` `min_speed` ``), which :func:`in_flags` turns into flags (``--min-speed``).

Importing it loads no numerical library, so that ``--help`` and usage errors answer at once.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from legid import _allocator, _blas  # noqa: F401  (before numpy)
from legid.command import OutputRequest, analyze_log
from legid.command_errors import EXIT_OK, run_guarded
from legid.errors import LegidError, OutputError, UsageError
from legid.friction import FRICTION_TERMS, TERM_MEANING, FrictionModel
from legid.options import (
    ACCEL_BIAS_MODES,
    CHUNK_SAMPLES,
    DEFAULT_BLOCK_SAMPLES,
    DEFAULT_METHODS,
    DEFAULT_MIN_SPEED,
    FILTER_NAMES,
    METHOD_NAMES,
    STILL_BODY_MODES,
    STREAM_ABOVE_VALUES,
    STREAM_MODES,
    VELOCITY_CHOICES,
    AnalysisOptions,
    MethodName,
)
from legid.outputs import exit_cleanly_on_sigterm

#: Option (Python name) -> its flag, for messages.
FLAGS: dict[str, str] = {
    "limbs": "--limb", "methods": "--methods", "filter": "--filter", "urdf": "--urdf",
    "topics": "--topic", "topics_file": "--topics-file", "holdout": "--holdout",
    "window_s": "--window", "friction": "--friction", "velocity": "--velocity",
    "min_speed": "--min-speed", "encoder_resolution": "--encoder-resolution",
    "imu_bias_std": "--imu-bias-std", "filter_cutoff_hz": "--cutoff",
    "rotation": "--no-rotation", "use_imu": "--no-imu", "still_body": "--still-body",
    "accel_bias": "--accel-bias",
    "params": "--params", "identify_swing": "--identify-swing",
    "contact_method": "--contact-method", "contact_cutoff_hz": "--contact-cutoff",
    "json": "--json", "rrd": "--rrd", "report": "--report", "stream": "--stream",
    "block_samples": "--block-samples", "force": "--force", "log": "LOG",
    "prior_urdf": "--prior-urdf", "urdf_out": "--urdf-out",
    "jobs": "--jobs", "scheduler": "--scheduler",
    "rrd_full_rate": "--rrd-full-rate", "mesh_paths": "--mesh-path",
}
_OPTION = re.compile(r"`([a-z_]+)(?:='([^']*)')?`")


def in_flags(message: str, flags: dict[str, str] | None = None) -> str:
    """A library message with its option names (`` `min_speed` ``, `` `stream='off'` ``) given
    as this command's flags (``--min-speed``, ``--stream off``; ``flags``: another command's
    table)."""
    table = FLAGS if flags is None else flags

    def flag(match: re.Match[str]) -> str:
        name, value = match.group(1), match.group(2)
        if name not in table:
            return match.group(0)
        return table[name] if value is None else f"{table[name]} {value}"

    return _OPTION.sub(flag, message)


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so usage errors get our one-line format."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message} (see legid-analyze --help)")


def build_parser() -> argparse.ArgumentParser:
    """The ``legid-analyze`` argument parser."""
    p = _Parser(
        prog="legid-analyze",
        description=(
            "Identify the base inertial and friction parameters of every limb of a legged robot "
            "from a ROS 2 / MCAP log (IMU-decoupled limbs; direct, E-B and acceleration-free "
            "methods), validate them on a held-out part, and report."
        ),
    )
    p.add_argument("log", nargs="+",
                   help="MCAP file, rosbag2 folder or ROS 1 bag; several (files, folders of "
                        "logs, glob patterns) of one robot are identified together")
    p.add_argument("--limb", action="append", dest="limbs", metavar="NAME",
                   help="analyze only this limb (repeatable; default: every limb)")
    p.add_argument("--methods", default=None,
                   help=f"comma-separated subset of {','.join(METHOD_NAMES)}, or 'all' or "
                        f"'none' (default: {','.join(DEFAULT_METHODS)}, and consistent with "
                        "--urdf-out or --prior-urdf; 'none' with --params)")
    p.add_argument("--filter", choices=FILTER_NAMES, default="savgol",
                   help="differentiation filter (default: savgol)")
    p.add_argument("--urdf", help="robot description to use instead of the one in the log")
    p.add_argument("--prior-urdf", metavar="FILE",
                   help="CAD model the consistent method regularizes towards (default: the "
                        "robot description analyzed, --urdf or the log's)")
    p.add_argument("--urdf-out", metavar="OUT.urdf",
                   help="write the robot description with the consistent method's identified "
                        "inertials and joint friction of the analyzed limbs")
    p.add_argument("--topic", action="append", default=[], metavar="KEY=TOPIC",
                   help="remap a topic, e.g. --topic imu=/body/imu (repeatable)")
    p.add_argument("--topics-file", help="TOML file of topic remappings")
    p.add_argument("--holdout", type=_number, default=0.25, metavar="F",
                   help="fraction at the end of the log kept for validation (default: 0.25)")
    p.add_argument("--window", type=_number, dest="window_s", metavar="SECONDS",
                   help="integration window of the acceleration-free form")
    p.add_argument("--friction", default=None,
                   help="friction terms: any of "
                        + ", ".join(f"{t} ({TERM_MEANING[t]})" for t in FRICTION_TERMS)
                        + " (default: fv,fc, and fo on a limb whose torques show an offset)")
    p.add_argument("--velocity", choices=VELOCITY_CHOICES, default="auto",
                   help="how the log's velocities (joints, gyro) relate in time to positions: "
                        "auto (the log's metadata, else instantaneous), instantaneous, or "
                        "backward_difference (half a sample late, as PyBullet and many drives)")
    p.add_argument("--cutoff", metavar="[KEY=]HZ,...", default=None,
                   help="filter cutoff(s) by hand instead of the bandwidth rule: HZ for every "
                        "joint, or KEY=HZ pairs with KEY joints, imu or a joint's name (sets "
                        "its limb's filter); also [filter] cutoff_hz in --topics-file")
    p.add_argument("--min-speed", type=_number, default=DEFAULT_MIN_SPEED, metavar="RAD_S",
                   help="leave out samples where a joint of the limb is slower than this "
                        f"(Coulomb friction is undefined at rest; default {DEFAULT_MIN_SPEED})")
    p.add_argument("--encoder-resolution", type=_number, default=None, metavar="RAD",
                   help="joint encoder step, whose quantization error direct corrects for "
                        "(errors in variables); default: found from the logged positions when "
                        "they lie on a grid; 0: no correction")
    p.add_argument("--imu-bias-std", metavar="GYRO,ACCEL", default=None,
                   help="1-sigma residual IMU biases after calibration [rad/s, m/s²]; their "
                        "effect on every estimate is added to its standard error (a constant "
                        "bias is invisible in the residuals)")
    p.add_argument("--no-rotation", action="store_true",
                   help="ablation: ignore the body's rotation (the paper's §2 simplification)")
    p.add_argument("--still-body", nargs="?", const="on", default="auto",
                   choices=STILL_BODY_MODES, metavar="auto|on|off",
                   help="the body is still (welded, on a bench): gravity once from the whole "
                        "log's mean specific force, ω = 0, no per-sample IMU noise; auto: when "
                        "the IMU shows no motion (default: auto; --still-body alone: on)")
    p.add_argument("--accel-bias", default="auto", choices=ACCEL_BIAS_MODES,
                   metavar="auto|on|off",
                   help="the accelerometer's constant bias: on: estimated with each limb's "
                        "parameters (its error in the covariance); off: its sigma propagated; "
                        "auto: estimated where the data determine it (default)")
    p.add_argument("--no-imu", action="store_true",
                   help="ablation: ignore the IMU; assume the body fixed and upright")
    p.add_argument("--params", metavar="FILE.json",
                   help="estimate foot contact forces with the base parameters of a previous "
                        "legid-analyze --json (e.g. of a hang log); no identification unless "
                        "--methods is given")
    p.add_argument("--identify-swing", action="store_true",
                   help="with --params: also identify every limb from the swing phases of this "
                        "(walking) log, found where the contact force estimated with --params "
                        "is ~0")
    p.add_argument("--contact-method", default="eb", choices=METHOD_NAMES,
                   help="whose estimates give the contact forces (default: eb)")
    p.add_argument("--contact-cutoff", type=_number, default=None, metavar="HZ",
                   help="low-pass cutoff of the contact forces (default: 10 Hz; 0: none)")
    p.add_argument("--json", dest="json_out", metavar="OUT", help="write the results as JSON")
    p.add_argument("--rrd", metavar="OUT.rrd",
                   help="write the diagnostics for the Rerun viewer (default with --json: "
                        "beside it, OUT.rrd; open with `rerun OUT.rrd`)")
    p.add_argument("--no-rrd", action="store_true", help="do not write the .rrd")
    p.add_argument("--rrd-full-rate", action="store_true",
                   help="log every sample in the .rrd (default: long series decimated for "
                        "display, ~0.5 MB per second of log)")
    p.add_argument("--mesh-path", action="append", default=[], metavar="DIR",
                   help="folder the .rrd may read the robot's meshes from (repeatable); a URDF "
                        "from the log gets no meshes without it, an --urdf file its own package's")
    p.add_argument("--report", metavar="DIR",
                   help="write a static report (Markdown + PNG figures; needs matplotlib, the "
                        "'report' extra) into DIR")
    p.add_argument("--stream", choices=STREAM_MODES, default="auto",
                   help="analyze the log block by block in bounded memory (an indexed MCAP "
                        "file; same estimates; no .rrd, report or contact forces): auto "
                        f"(default) streams logs of more than {STREAM_ABOVE_VALUES:,} joint "
                        "values, about 17 minutes of 16 joints at 1 kHz")
    p.add_argument("--block-samples", type=int, default=DEFAULT_BLOCK_SAMPLES, metavar="N",
                   help=f"samples per block when streaming (a multiple of {CHUNK_SAMPLES}; "
                        f"default {DEFAULT_BLOCK_SAMPLES})")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="worker processes for several logs, or for the limbs of one log and "
                        "a streamed log's blocks (default: the cores; 1: serial)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="with several logs: run on this Dask scheduler (tcp://host:8786), or "
                        "'local' to start a LocalCluster of --jobs workers; the logs must be "
                        "readable where the workers run (docs/fleet.md)")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--wide", action="store_true",
                   help="print every expression whole and every method side by side (default: "
                        "fit the terminal's width)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def _number(text: str) -> float:
    """A finite number (argparse type): NaN and infinities are usage errors."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _methods(text: str | None, has_params: bool, wants_consistent: bool = False
             ) -> tuple[MethodName, ...]:
    if text is None:
        if wants_consistent:
            return (*DEFAULT_METHODS, "consistent")
        return () if has_params else DEFAULT_METHODS
    if text in ("all", "none"):
        return METHOD_NAMES if text == "all" else ()
    names = tuple(m.strip() for m in text.split(",") if m.strip())
    if not names:
        raise UsageError("--methods is empty: give method names, 'all' or 'none'")
    unknown = [m for m in names if m not in METHOD_NAMES]
    if unknown:
        raise UsageError(f"unknown method(s) {', '.join(unknown)}: expected a subset of "
                         f"{', '.join(METHOD_NAMES)}, 'all' or 'none'")
    return tuple(dict.fromkeys(m for n in names for m in METHOD_NAMES if m == n))


def _friction(text: str | None) -> FrictionModel:
    if text is None:
        return FrictionModel.default()
    # The names before the one vocabulary (fv, fc, fo, ia) are still understood.
    former = {"viscous": "fv", "coulomb": "fc", "offset": "fo", "armature": "ia"}
    return FrictionModel.from_terms(former.get(t.strip(), t.strip()) for t in text.split(","))


def _imu_bias_std(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        gyro, accel = (float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(
            f"--imu-bias-std expects GYRO,ACCEL (two numbers, rad/s and m/s²), got {text!r}"
        ) from None
    return gyro, accel


def _cutoffs(text: str | None) -> dict[str, float] | None:
    """``--cutoff``: ``HZ`` (every joint) or ``KEY=HZ,...``."""
    if text is None:
        return None
    out: dict[str, float] = {}
    for item in text.split(","):
        key, sep, value = item.rpartition("=")
        key = key.strip() if sep else "joints"
        try:
            out[key or "joints"] = float(value)
        except ValueError:
            raise UsageError(f"--cutoff {text!r}: expected HZ or KEY=HZ pairs (KEY joints, imu "
                             "or a joint's name), e.g. --cutoff 4 or --cutoff joints=4,imu=2"
                             ) from None
    return out


def options_from_args(args: argparse.Namespace) -> AnalysisOptions:
    """Turn parsed arguments into validated :class:`AnalysisOptions`."""
    methods = _methods(args.methods, bool(args.params),
                       wants_consistent=bool(args.urdf_out or args.prior_urdf))
    if not methods and not args.params:
        raise UsageError("--methods none needs --params FILE.json (there is nothing else to do)")
    options = AnalysisOptions(
        limbs=tuple(args.limbs) if args.limbs else None,
        methods=methods,
        filter=args.filter,
        holdout=args.holdout,
        urdf=args.urdf,
        topics=tuple(args.topic),
        topics_file=args.topics_file,
        friction=_friction(args.friction),
        rotation=not args.no_rotation,
        use_imu=not args.no_imu,
        window_s=args.window_s,
        min_speed=args.min_speed,
        velocity=args.velocity,
        encoder_resolution=args.encoder_resolution,
        imu_bias_std=_imu_bias_std(args.imu_bias_std),
        filter_cutoff_hz=_cutoffs(args.cutoff),
        still_body=args.still_body,
        accel_bias=args.accel_bias,
        stream=args.stream,
        block_samples=args.block_samples,
        prior_urdf=args.prior_urdf,
    )
    options.validate()
    return options


def request_from_args(args: argparse.Namespace) -> OutputRequest:
    """The outputs the arguments ask for: the .rrd is --rrd, else beside --json, else none;
    --no-rrd wins."""
    rrd, implied = None, False
    if not args.no_rrd:
        if args.rrd is not None:
            rrd = str(args.rrd)
        elif args.json_out:
            rrd, implied = str(Path(args.json_out).with_suffix(".rrd")), True
    return OutputRequest(
        json=args.json_out, rrd=rrd, rrd_implied=implied, report=args.report,
        params=args.params, identify_swing=args.identify_swing,
        contact_method=args.contact_method, contact_cutoff_hz=args.contact_cutoff,
        force=args.force, in_process=args.debug, urdf_out=args.urdf_out,
        rrd_full_rate=args.rrd_full_rate, mesh_paths=tuple(args.mesh_path),
    )


def _message(err: LegidError) -> str:
    """The error's one line, in this command's terms."""
    if isinstance(err, OutputError) and err.exists:
        return f"{err.target} exists: choose another path or pass --force"
    return in_flags(str(err))


def _library_warnings(caught: Sequence[warnings.WarningMessage]) -> tuple[str, ...]:
    """Python warnings a library raised during the run (numpy's RuntimeWarnings), one line each,
    without repeats."""
    return tuple(dict.fromkeys(
        f"{w.category.__name__} in {Path(w.filename).name}:{w.lineno}: {w.message}"
        for w in caught))


def run(argv: Sequence[str] | None = None) -> int:
    """Run ``legid-analyze`` and return its exit code."""
    debug = "--debug" in (argv if argv is not None else sys.argv[1:])
    exit_cleanly_on_sigterm()  # SIGTERM removes temporaries, like Ctrl-C
    return run_guarded("legid-analyze", lambda: _analyze(argv, debug), debug=debug,
                       message=_message)


def _analyze(argv: Sequence[str] | None, debug: bool) -> int:
    args = build_parser().parse_args(argv)
    options = options_from_args(args)
    request = request_from_args(args)
    from legid.live_output import LiveOutput
    from legid.log_paths import expand_logs

    logs = expand_logs(args.log)
    pooled = len(logs) > 1
    with LiveOutput(quiet=args.quiet, wide=args.wide, translate=in_flags,
                    incremental=not request.identify_swing and not pooled) as out, \
            warnings.catch_warnings(record=not debug) as caught:
        if not debug:  # a library's warnings join ours instead of going to stderr
            warnings.simplefilter("always")
        if not pooled:
            result = analyze_log(logs[0], options, request,
                                 on_start=lambda: out.start(logs[0]), on_setup=out.setup,
                                 on_limb=out.limb, on_writing=out.writing, jobs=args.jobs)
        else:
            from legid.command import analyze_logs_command

            out.start(f"{len(logs)} logs ({logs[0]}, …)")
            result = analyze_logs_command(logs, options, request, jobs=args.jobs,
                                          scheduler=args.scheduler)
        out.finish(result.analysis, result.contact_forces,
                   [*result.written, *(in_flags(n) for n in result.notes)],
                   extra_warnings=_library_warnings(caught or []))
    if result.pooled is not None and not args.quiet:
        from legid.pooled_output import format_sources

        print("\n" + format_sources(result.pooled))
    if result.validation and not args.quiet:
        from legid.validation import format_validation

        print("\n" + "\n".join(format_validation(result.validation)))
    return EXIT_OK


def main() -> None:
    """Console entry point."""
    raise SystemExit(run())


if __name__ == "__main__":
    main()

