"""``legid-fleet DIR --out OUTDIR``: every robot's logs identified one by one and pooled, and
what changed from one log of a robot to its next (``docs/fleet.md``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from legid import _allocator, _blas  # noqa: F401  (before numpy)
from legid.cli import FLAGS, _imu_bias_std, in_flags
from legid.command_errors import EXIT_OK, run_guarded
from legid.errors import LegidError, OutputError, UsageError
from legid.options import FILTER_NAMES, METHOD_NAMES, AnalysisOptions, MethodName

FLEET_FLAGS = {**FLAGS, "fleet": "DIR", "out": "--out", "threshold": "--threshold",
               "jobs": "--jobs", "scheduler": "--scheduler"}


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so usage errors get the one-line format."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message} (see legid-fleet --help)")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="legid-fleet", description=(
        "Identify every log of every robot of DIR (DIR/<robot>/*.mcap) on its own and pooled "
        "per robot; list the base parameters that changed from a robot's previous log"))
    p.add_argument("fleet", metavar="DIR", help="a folder with one folder of logs per robot")
    p.add_argument("--out", required=True, metavar="OUTDIR",
                   help="folder for summary.csv, changes.csv and the plots")
    p.add_argument("--threshold", type=float, default=4.0, metavar="SIGMA",
                   help="a change is flagged above this many combined standard errors "
                        "(default: 4)")
    p.add_argument("--methods", default="direct",
                   help=f"comma-separated subset of {','.join(METHOD_NAMES)} or 'all' "
                        "(default: direct)")
    p.add_argument("--limb", action="append", dest="limbs", metavar="NAME",
                   help="identify only this limb (repeatable; default: all)")
    p.add_argument("--filter", choices=FILTER_NAMES, default="savgol",
                   help="differentiation filter (default: savgol)")
    p.add_argument("--holdout", type=float, default=0.25, metavar="F",
                   help="fraction at the end of each log kept for validation (default: 0.25)")
    p.add_argument("--imu-bias-std", metavar="GYRO,ACCEL", default=None,
                   help="your IMU calibration's residual biases (1σ) [rad/s, m/s²], as for "
                        "legid-analyze: their effect enters every standard error, so that "
                        "changes of the gravity terms are not over-flagged")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="worker processes (default: the cores; 1: serial)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on this Dask scheduler (tcp://host:8786), or 'local' for a "
                        "LocalCluster of --jobs workers; the logs must be readable where the "
                        "workers run")
    p.add_argument("--force", action="store_true", help="replace an earlier OUTDIR")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def _methods(text: str) -> tuple[MethodName, ...]:
    if text == "all":
        return METHOD_NAMES
    names = tuple(m.strip() for m in text.split(",") if m.strip())
    unknown = [m for m in names if m not in METHOD_NAMES]
    if unknown or not names:
        raise UsageError(f"--methods: unknown {', '.join(unknown) or 'empty list'}; expected "
                         f"a subset of {','.join(METHOD_NAMES)} or 'all'")
    return names  # type: ignore[return-value]


def run(argv: Sequence[str] | None = None) -> int:
    """Run ``legid-fleet`` and return its exit code."""
    debug = "--debug" in (argv if argv is not None else sys.argv[1:])
    return run_guarded("legid-fleet", lambda: _fleet(argv), debug=debug, message=_message)


def _fleet(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    options = AnalysisOptions(limbs=tuple(args.limbs) if args.limbs else None,
                              methods=_methods(args.methods), filter=args.filter,
                              holdout=args.holdout,
                              imu_bias_std=_imu_bias_std(args.imu_bias_std))
    options.validate()
    from legid.fleet import analyze_fleet, fleet_logs
    from legid.fleet_output import write_fleet
    from legid.outputs import check_target
    from legid.parallel import runner

    if not args.threshold > 0:
        raise UsageError(f"--threshold must be a positive number of standard errors, got "
                         f"{args.threshold}")
    check_target(args.out, force=args.force, kind="folder")
    robots = fleet_logs(args.fleet)
    work = runner(args.jobs, args.scheduler, tasks=sum(len(v) for v in robots.values()))
    try:
        result = analyze_fleet(args.fleet, options, threshold=args.threshold, runner=work)
    finally:
        work.close()
    lines = write_fleet(result, args.out, force=args.force)
    if not args.quiet:
        for history in result.robots:
            flagged = [c for c in result.changes if c.robot == history.robot]
            print(f"{history.robot}: {len(history.logs)} logs, {len(flagged)} changes "
                  f"above {result.threshold:g}σ")
            for c in flagged:
                print(f"  {c.log} {c.limb} {c.parameter} ({c.method}): {c.previous:.4g} -> "
                      f"{c.new:.4g} ({c.change_sigma:+.1f}σ)")
        print("\n".join(lines))
    return EXIT_OK


def _message(err: LegidError) -> str:
    if isinstance(err, OutputError) and err.exists:
        return f"{err.target} exists: choose another path or pass --force"
    return in_flags(str(err), FLEET_FLAGS)


def main() -> None:
    """Console entry point."""
    raise SystemExit(run())


if __name__ == "__main__":
    main()
