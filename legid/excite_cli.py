"""``legid-excite``: design an excitation trajectory for a robot's limbs (``docs/excitation.md``).

Writes ``OUT.csv``, ``OUT.mcap`` (one ``trajectory_msgs/msg/JointTrajectory``) and ``OUT.json``
(criterion, condition number and predicted standard errors). Exit codes: 0 success, 1 the design
failed, 2 bad usage; errors are one line (``--debug`` for the traceback).
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from legid import _allocator, _blas  # noqa: F401  (before numpy)
from legid.command_errors import EXIT_OK, run_guarded
from legid.errors import UsageError

_FLAGS = {"urdf": "--urdf", "limb": "--limb", "duration": "--duration",
          "base_frequency": "--base-frequency", "harmonics": "--harmonics",
          "criterion": "--criterion", "starts": "--starts", "time_budget": "--time-budget",
          "max_acceleration": "--max-acceleration", "rate": "--rate",
          "torque_noise": "--torque-noise", "force": "--force", "min_speed": "--min-speed",
          "synchronized": "--free-reversals", "accel_bias": "--accel-bias",
          "accel_bias_std": "--accel-bias-std"}
_OPTION = re.compile(r"`([a-z_]+)`")


def in_flags(message: str) -> str:
    """A library message with its option names (`` `limb` ``) given as flags (``--limb``)."""
    return _OPTION.sub(lambda m: _FLAGS.get(m.group(1), m.group(0)), message)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message} (see legid-excite --help)")


def build_parser() -> argparse.ArgumentParser:
    """The ``legid-excite`` argument parser."""
    p = _Parser(prog="legid-excite", description=(
        "Design a periodic excitation (finite Fourier series per joint, at rest at both ends) "
        "that makes a robot's base parameters identifiable, within its URDF joint limits."))
    p.add_argument("--out", type=Path, required=True,
                   help="trajectory file OUT.csv; OUT.mcap and OUT.json are written beside it")
    p.add_argument("--urdf", type=Path, help="robot description (default: paper16)")
    p.add_argument("--limb", action="append", default=[],
                   help="limb to excite (repeat or comma-separate; default: every limb)")
    p.add_argument("--duration", type=float, default=20.0, help="[s] (default: 20)")
    p.add_argument("--seed", type=int, default=1, help="seed of the random starts (default: 1)")
    p.add_argument("--criterion", choices=("d-optimal", "condition"), default="d-optimal",
                   help="maximise log det of the information (default) or minimise the "
                   "condition number of the base regressor")
    p.add_argument("--harmonics", type=int, default=5, help="harmonics per joint (default: 5)")
    p.add_argument("--base-frequency", type=float, default=0.2,
                   help="[Hz] fundamental, rounded to a whole number of periods (default: 0.2)")
    p.add_argument("--starts", type=int, default=3, help="random starts per limb (default: 3)")
    p.add_argument("--time-budget", type=float, default=75.0,
                   help="[s] for the whole optimization (default: 75)")
    p.add_argument("--max-acceleration", type=float, default=3.0,
                   help="[rad/s²] bound on every joint's acceleration (default: 3; the "
                   "analysis' torque filter distorts faster motions)")
    p.add_argument("--min-speed", type=float, default=0.05,
                   help="[rad/s] every joint at least this fast outside the short windows "
                   "around the reversals all joints of a limb share (default: 0.05)")
    p.add_argument("--free-reversals", action="store_true",
                   help="let each joint reverse anywhere (no shared reversals, no speed floor; "
                   "legid-analyze then keeps few samples)")
    p.add_argument("--rate", type=float, default=1000.0, help="[Hz] output rate (default: 1000)")
    p.add_argument("--torque-noise", type=float, default=0.05,
                   help="[N·m] torque-sensor noise of the predicted standard errors (default: "
                   "0.05, the realistic profile)")
    p.add_argument("--accel-bias", choices=("auto", "on", "off"), default="auto",
                   help="what legid-analyze will do with the accelerometer's constant bias (its "
                   "option of the same name; default: auto, estimated): auto/on optimize and "
                   "predict the parameters with the bias estimated beside them; off: its σ "
                   "(--accel-bias-std) propagated")
    p.add_argument("--accel-bias-std", type=float, default=1e-3 * 9.80665,
                   help="[m/s²] accelerometer residual bias, 1σ per axis (default: 0.0098, the "
                   "realistic profile): with --accel-bias off the d-optimal criterion counts it "
                   "(0: torque noise only); auto estimates the directions the motion determines "
                   "to better than half of it")
    p.add_argument("--no-reference", action="store_true",
                   help="do not simulate the recorder's excitations for comparison")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def _outputs(out: Path) -> tuple[Path, Path, Path]:
    stem = out.with_suffix("") if out.suffix.lower() in (".csv", ".mcap", ".json") else out
    return (stem.with_name(stem.name + ".csv"), stem.with_name(stem.name + ".mcap"),
            stem.with_name(stem.name + ".json"))


def run(args: argparse.Namespace) -> list[str]:
    """Design, write, and return the report lines."""
    from legid.excitation.plan import ExcitationSettings, design_excitation, predict_motion
    from legid.excitation.reference import recorder_motion, references_for
    from legid.excitation.report import report_lines, summary
    from legid.excitation.trajectory_file import csv_text, write_mcap_file
    from legid.model import RobotModel
    from legid.outputs import AtomicFile, check_target

    targets = _outputs(args.out)
    for target in targets:
        check_target(target, force=args.force)
    limbs = [name for item in args.limb for name in item.split(",") if name]
    settings = ExcitationSettings(
        duration_s=args.duration, frequency_hz=args.base_frequency, harmonics=args.harmonics,
        criterion=args.criterion, starts=args.starts, time_budget_s=args.time_budget,
        seed=args.seed, max_acceleration=args.max_acceleration, rate_hz=args.rate,
        torque_noise=args.torque_noise, synchronized=not args.free_reversals,
        min_speed=args.min_speed, accel_bias=args.accel_bias,
        accel_bias_std=args.accel_bias_std)
    settings.validate()
    urdf = args.urdf if args.urdf is not None else Path(
        str(resources.files("recorder") / "robots" / "paper16.urdf"))
    model = RobotModel.from_urdf_file(urdf)
    progress = None if args.quiet else _progress
    start = time.monotonic()
    design = design_excitation(model, settings, limbs=limbs or None, progress=progress)
    seconds = time.monotonic() - start
    before: dict[str, Any] = {}
    if not args.no_reference:
        for label, kind in references_for(args.urdf).items():
            if progress:
                progress(f"simulating the recorder's {label} hang for comparison")
            motion = recorder_motion(kind, urdf=args.urdf, duration_s=settings.duration_s,
                                     seed=settings.seed, rate_hz=settings.rate_hz)
            before[label] = predict_motion(model, motion, list(design.limbs), settings,
                                           bases={n: e.base for n, e in design.limbs.items()})
    record = summary(design, before, seconds, str(urdf))
    import json

    files = [AtomicFile(t, force=args.force) for t in targets]
    try:
        files[0].temp.write_text(csv_text(design.trajectory), encoding="utf-8")
        write_mcap_file(design.trajectory, files[1].temp, record)
        files[2].temp.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
        for f in files:
            f.commit()
    finally:
        for f in files:
            f.discard()
    return [*report_lines(design, before, seconds),
            f"wrote {targets[0]}, {targets[1]} and {targets[2]}"]


def _progress(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)

    def body() -> int:
        print("\n".join(run(build_parser().parse_args(argv))))
        return EXIT_OK

    return run_guarded("legid-excite", body, debug=debug, message=lambda e: in_flags(str(e)))


if __name__ == "__main__":
    raise SystemExit(main())
