"""``legid-analyze LOG``: identify every limb's base parameters and report them.

Exit codes: 0 success, 1 bad data (the log, the URDF, the identification), 2 bad usage.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from legid import _blas  # noqa: F401  (before numpy)
from legid.analysis_types import (
    CHUNK_SAMPLES,
    DEFAULT_BLOCK_SAMPLES,
    FILTERS,
    METHODS,
    STREAM_ABOVE_VALUES,
    STREAM_MODES,
    VELOCITY_CONVENTIONS,
    AnalysisOptions,
)
from legid.errors import LegidError, UsageError

if TYPE_CHECKING:
    from legid.contact_forces import FootForces
    from legid.diagnostics import BackgroundRrdWriter
    from legid.pipeline import Analysis
from legid.regressors import FrictionModel
from legid.sample_selection import DEFAULT_MIN_SPEED

EXIT_OK, EXIT_DATA, EXIT_USAGE = 0, 1, 2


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
    p.add_argument("log", help="MCAP file, rosbag2 folder or ROS 1 bag")
    p.add_argument("--limb", action="append", dest="limbs", metavar="NAME",
                   help="analyze only this limb (repeatable; default: every limb)")
    p.add_argument("--methods", default=None,
                   help=f"comma-separated subset of {','.join(METHODS)}, or 'none' (default: "
                        "all; 'none' with --params)")
    p.add_argument("--filter", choices=FILTERS, default="savgol",
                   help="differentiation filter (default: savgol)")
    p.add_argument("--urdf", help="robot description to use instead of the one in the log")
    p.add_argument("--topic", action="append", default=[], metavar="KEY=TOPIC",
                   help="remap a topic, e.g. --topic imu=/body/imu (repeatable)")
    p.add_argument("--topics-file", help="TOML file of topic remappings")
    p.add_argument("--holdout", type=float, default=0.25, metavar="F",
                   help="fraction at the end of the log kept for validation (default: 0.25)")
    p.add_argument("--window", type=float, dest="window_s", metavar="SECONDS",
                   help="integration window of the acceleration-free form")
    p.add_argument("--friction", default="viscous,coulomb",
                   help="friction terms: any of viscous,coulomb,offset,armature "
                        "(default: viscous,coulomb)")
    p.add_argument("--velocity", choices=VELOCITY_CONVENTIONS, default="auto",
                   help="how the log's velocities (joints, gyro) relate in time to positions: "
                        "auto (the log's metadata, else instantaneous), instantaneous, or "
                        "backward_difference (half a sample late, as PyBullet and many drives)")
    p.add_argument("--min-speed", type=float, default=DEFAULT_MIN_SPEED, metavar="RAD_S",
                   help="leave out samples where a joint of the limb is slower than this "
                        f"(Coulomb friction is undefined at rest; default {DEFAULT_MIN_SPEED})")
    p.add_argument("--encoder-resolution", type=float, default=None, metavar="RAD",
                   help="joint encoder step, whose quantization error direct corrects for "
                        "(errors in variables); default: found from the logged positions when "
                        "they lie on a grid; 0: no correction")
    p.add_argument("--imu-bias-std", metavar="GYRO,ACCEL", default=None,
                   help="1-sigma residual IMU biases after calibration [rad/s, m/s²]; their "
                        "effect on every estimate is added to its standard error (a constant "
                        "bias is invisible in the residuals)")
    p.add_argument("--no-rotation", action="store_true",
                   help="ablation: ignore the body's rotation (the paper's §2 simplification)")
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
    p.add_argument("--contact-method", default="eb", choices=METHODS,
                   help="whose estimates give the contact forces (default: eb)")
    p.add_argument("--contact-cutoff", type=float, default=None, metavar="HZ",
                   help="low-pass cutoff of the contact forces (default: 10 Hz)")
    p.add_argument("--json", dest="json_out", metavar="OUT", help="write the results as JSON")
    p.add_argument("--rrd", metavar="OUT.rrd",
                   help="write the diagnostics for the Rerun viewer (default with --json: "
                        "beside it, OUT.rrd; open with `rerun OUT.rrd`)")
    p.add_argument("--no-rrd", action="store_true", help="do not write the .rrd")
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
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def _friction(text: str) -> FrictionModel:
    terms = {t.strip() for t in text.split(",") if t.strip()}
    known = {"viscous", "coulomb", "offset", "armature"}
    if terms - known:
        raise UsageError(
            f"unknown friction term(s) {', '.join(sorted(terms - known))}: "
            f"expected any of {', '.join(sorted(known))}"
        )
    return FrictionModel(**{name: name in terms for name in known})


def options_from_args(args: argparse.Namespace) -> AnalysisOptions:
    """Turn parsed arguments into validated :class:`AnalysisOptions`."""
    if args.methods is None:
        methods = () if args.params else METHODS
    elif args.methods in ("all", "none"):
        methods = METHODS if args.methods == "all" else ()
    else:
        methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
        if not methods:
            raise UsageError("--methods is empty: give method names, 'all' or 'none'")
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
        stream=args.stream,
        block_samples=args.block_samples,
    )
    options.validate()
    return options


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


def _contact_forces(
    analysis: Analysis, args: argparse.Namespace, notes: list[str]
) -> dict[str, FootForces] | None:
    """Foot contact forces: with --params, or with the log's own identification when the log has
    true contact wrenches to compare with (not for a streamed log: they need every sample)."""
    from legid.contact_forces import DEFAULT_CUTOFF_HZ, estimate_contact_forces, load_parameters

    if analysis.streamed:  # --params was refused before the analysis
        if analysis.recording.contacts:
            notes.append("contact forces: not estimated (the log was analyzed block by block; "
                         "--stream off estimates them)")
        return None
    if args.params:
        parameters = load_parameters(args.params, method=args.contact_method)
    elif analysis.recording.contacts and args.contact_method in analysis.options.methods:
        parameters = None
    else:
        return None
    cutoff = DEFAULT_CUTOFF_HZ if args.contact_cutoff is None else args.contact_cutoff
    return estimate_contact_forces(
        analysis, parameters, method=args.contact_method, cutoff_hz=cutoff
    )


def _identify_swing(
    args: argparse.Namespace, options: AnalysisOptions, forces: dict[str, FootForces] | None
) -> Analysis:
    """Re-analyze the log identifying each limb on its swing phases only."""
    from legid.contact_forces import swing_windows
    from legid.pipeline import analyze

    if forces is None:
        raise UsageError("--identify-swing needs --params FILE.json to find the swing phases")
    methods = options.methods or METHODS
    windows = swing_windows(forces)
    swing = dataclasses.replace(options, methods=methods, sample_windows=windows)
    return analyze(args.log, swing)


def _rrd_path(args: argparse.Namespace) -> str | None:
    """The .rrd to write: --rrd, else beside --json, else none; --no-rrd wins."""
    if args.no_rrd:
        return None
    if args.rrd:
        return str(args.rrd)
    if args.json_out:
        from legid.diagnostics import default_rrd_path

        return str(default_rrd_path(args.log, args.json_out))
    return None


def _streaming_choice(
    args: argparse.Namespace, options: AnalysisOptions, rrd_out: str | None, notes: list[str]
) -> tuple[AnalysisOptions, str | None]:
    """Options with the stream mode settled (on/off), and the .rrd still to write.

    A streamed analysis keeps no whole-log signals: an explicit --rrd, --report, --params or
    --identify-swing is refused; the .rrd implied by --json is skipped, with a note.
    """
    from legid.pipeline import streams

    streamed = streams(args.log, options)
    if not streamed:
        return dataclasses.replace(options, stream="off"), rrd_out
    wants = [flag for flag, given in (("--rrd", args.rrd and not args.no_rrd),
                                      ("--report", args.report), ("--params", args.params),
                                      ("--identify-swing", args.identify_swing)) if given]
    if wants:
        why = "" if options.stream == "on" else " (it is long: --stream auto chose blocks)"
        raise UsageError(
            f"{', '.join(wants)} need(s) the whole log in memory, and {args.log} is analyzed "
            f"block by block{why}: drop {', '.join(wants)} or pass --stream off"
        )
    if rrd_out is not None:
        notes.append(f"diagnostics: not written (the log was analyzed block by block; "
                     f"--stream off writes {rrd_out})")
    return dataclasses.replace(options, stream="on"), None


def _background_writer(
    rrd_out: str | None, *, force: bool, debug: bool
) -> BackgroundRrdWriter | None:
    """A forked .rrd writer, or None (no .rrd, no fork on this platform, or --debug: in-process
    writing shows tracebacks)."""
    if rrd_out is None or debug:
        return None
    from legid.diagnostics import BackgroundRrdWriter, can_write_in_background

    return BackgroundRrdWriter(rrd_out, force=force) if can_write_in_background() else None


def _write_outputs(
    args: argparse.Namespace,
    analysis: Analysis,
    forces: dict[str, FootForces] | None,
    rrd_out: str | None,
    *,
    in_process: bool,
) -> list[str]:
    """Write the JSON, the .rrd when ``in_process`` and the report; returns what was written."""
    from legid.report import to_document, write_json

    written: list[str] = []
    if args.json_out:
        write_json(to_document(analysis, contact_forces=forces), args.json_out, force=args.force)
        written.append(f"results: {args.json_out}")
    if (rrd_out and in_process) or args.report:
        from legid.predictions import predict_torques

        predictions = predict_torques(analysis)
        if rrd_out and in_process:
            from legid.diagnostics import write_rrd

            write_rrd(analysis, rrd_out, force=args.force, predictions=predictions,
                      contact_forces=forces)
        if args.report:
            from legid.plots import write_report

            page = write_report(analysis, args.report, force=args.force,
                                predictions=predictions, contact_forces=forces)
            written.append(f"report: {page}")
    return written


def run(argv: Sequence[str] | None = None) -> int:
    """Run ``legid-analyze`` and return its exit code."""
    debug = "--debug" in (argv if argv is not None else sys.argv[1:])
    try:
        args = build_parser().parse_args(argv)
        rrd_out = _rrd_path(args)
        options = options_from_args(args)
        if not Path(args.log).exists():
            raise UsageError(f"{args.log}: no such file or folder: give the path of a log")
        notes: list[str] = []
        options, rrd_out = _streaming_choice(args, options, rrd_out, notes)
        for out in (args.json_out, rrd_out):
            if out and Path(out).exists() and not args.force:
                raise UsageError(f"{out} exists: choose another path or pass --force")
        from legid.pipeline import analyze
        from legid.report import format_summary

        writer = _background_writer(rrd_out, force=args.force, debug=debug)
        # The .rrd and the report show every method's torque prediction on every sample: the
        # analysis keeps them from the regressor rows it evaluates anyway. A background writer
        # evaluates them itself, on the other core, so then only --report needs them kept.
        options = dataclasses.replace(
            options, keep_predictions=bool(args.report or (rrd_out and writer is None)))
        try:
            # Limbs go to the writer as they are done, unless --identify-swing replaces them.
            stream_limbs = writer is not None and not args.identify_swing
            analysis = analyze(
                args.log, options,
                on_conditioned=writer.start if writer is not None else None,
                on_limb=writer.limb_done if stream_limbs and writer is not None else None,
            )
            forces = _contact_forces(analysis, args, notes)
            if args.identify_swing:
                analysis = _identify_swing(args, options, forces)
            if writer is not None:
                writer.submit(analysis, forces)  # the child writes while this process goes on
            written = _write_outputs(args, analysis, forces, rrd_out, in_process=writer is None)
            summary = None if args.quiet else format_summary(
                analysis, color=sys.stdout.isatty(), contact_forces=forces)
            if writer is not None:
                writer.wait()
        finally:
            if writer is not None:
                writer.abort()
        if rrd_out:
            written.insert(1 if args.json_out else 0,
                           f"diagnostics: {rrd_out} (open with `rerun {rrd_out}`)")
        if summary is not None:
            print(summary)
            if written or notes:
                print("\n" + "\n".join([*written, *notes]))
        return EXIT_OK
    except UsageError as err:
        if debug:
            raise
        print(f"legid-analyze: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except LegidError as err:
        if debug:
            raise
        print(f"legid-analyze: error: {err}", file=sys.stderr)
        return EXIT_DATA
    except KeyboardInterrupt:
        print("legid-analyze: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # a bug, not bad input: one line, the traceback with --debug
        if debug:
            raise
        print(
            f"legid-analyze: internal error: {type(err).__name__}: {err}; rerun with --debug "
            "and report the traceback",
            file=sys.stderr,
        )
        return EXIT_DATA


def main() -> None:
    """Console entry point."""
    raise SystemExit(run())


if __name__ == "__main__":
    main()
