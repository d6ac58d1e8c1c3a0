"""Cost of the diagnostics: writing the ``.rrd`` (and the static report) vs the analysis.

Side by side in one run on ``recordings/paper16_hang.mcap`` (4 s at 1 kHz, 16 joints, the four
methods), the steps alternating in every round so that the shared machine's load hits them alike:

- ``analyze``: ``legid.pipeline.analyze`` as ``legid-analyze --no-rrd`` runs it;
- ``analyze + background .rrd``: what ``legid-analyze --rrd`` runs on Linux: the analysis and a
  :class:`legid.diagnostics.BackgroundRrdWriter` forked at conditioning and fed each limb as it
  is done (the child evaluates the limb's predictions itself), until the file is in place (the
  writer's rerun import happens in the child, inside this figure);
- in-process, for comparison: ``analyze`` with ``keep_predictions=True``, then ``write_rrd``
  (what ``--debug`` and platforms without ``fork`` do), and ``predict_torques(reuse=False)``
  (re-evaluating every regressor: what ``--rrd`` did before the analysis kept its predictions);
- ``write report``: ``write_report`` (``--report``; matplotlib).

First ``legid.cli.run`` itself, in this process, with ``--no-rrd`` and with ``--rrd`` (what the
command does after its imports: analysis, JSON, terminal summary, and the ``.rrd``): the budget
for ``--rrd`` is ≤ 20% of the first. Each figure is the best of ``repeats`` rounds (1 with
``--quick``). Then the whole commands (``legid-analyze LOG --json OUT --no-rrd`` vs
``--rrd OUT.rrd``, best of 3 alternating), which include Python's start and the imports.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from legid import AnalysisOptions, analyze
from legid.cli import run
from legid.diagnostics import BackgroundRrdWriter, write_rrd
from legid.predictions import predict_torques

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "recordings" / "paper16_hang.mcap"
BUDGET = 0.20


def _timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def _command(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_rrd")
    parser.add_argument("--quick", action="store_true", help="one round instead of fifteen")
    parser.add_argument("--log", type=Path, default=LOG)
    parser.add_argument("--no-report", action="store_true", help="skip the static report")
    parser.add_argument("--size-log", type=Path, action="append", default=[],
                        help="also measure the .rrd size of this log (repeatable)")
    parser.add_argument("--sizes-only", action="store_true",
                        help="only the .rrd sizes (decimated and full rate), no timings")
    args = parser.parse_args(argv)
    if args.sizes_only:
        _sizes([args.log, *args.size_log])
        return 0
    repeats = 1 if args.quick else 15
    best: dict[str, float] = {}

    def keep(step: str, seconds: float) -> None:
        best[step] = min(best.get(step, float("inf")), seconds)

    keeping = AnalysisOptions(keep_predictions=True)

    def background(out: Path) -> None:
        writer = BackgroundRrdWriter(out, force=True)
        try:
            # As legid-analyze --rrd: the child evaluates the predictions, the analysis does not.
            analysis = analyze(args.log, on_conditioned=writer.start,
                               on_limb=writer.limb_done)
            keep("tail", _timed(lambda: writer.finish(analysis))[0])
        finally:
            writer.abort()

    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "out.rrd"
        kept = analyze(args.log, keeping)
        cli_args = [str(args.log), "--json", str(Path(folder) / "o.json"), "--force", "--quiet"]
        for _ in range(repeats):
            keep("run_plain", _timed(lambda: run([*cli_args, "--no-rrd"]))[0])
            keep("run_rrd", _timed(lambda: run([*cli_args, "--rrd", str(out)]))[0])
            keep("analyze", _timed(lambda: analyze(args.log))[0])
            keep("background", _timed(lambda: background(out))[0])
            keep("keep", _timed(lambda: analyze(args.log, keeping))[0])
            keep("write", _timed(lambda: write_rrd(kept, out, force=True))[0])
            keep("again", _timed(lambda: predict_torques(kept, reuse=False))[0])
        size_mb = out.stat().st_size / 1e6
        if not args.no_report:
            from legid.report import write_report

            for _ in range(min(repeats, 3)):
                keep("report", _timed(lambda: write_report(
                    kept, Path(folder) / "report", force=True))[0])
        exe = str(Path(sys.executable).parent / "legid-analyze")
        base_cmd = [exe, str(args.log), "--json", str(Path(folder) / "o.json"), "--force",
                    "--quiet"]
        for _ in range(1 if args.quick else 5):
            keep("cmd_plain", _command([*base_cmd, "--no-rrd"]))
            keep("cmd_rrd", _command([*base_cmd, "--rrd", str(out)]))
    n = kept.inputs.signals.t_s.shape[0]
    t_analysis = best["analyze"]
    ratio = best["background"] / t_analysis - 1.0
    in_process = max(0.0, best["keep"] - t_analysis) + best["write"]

    def row(label: str, seconds: float, bold: bool = False) -> str:
        mark = "**" if bold else ""
        return f"| {mark}{label}{mark} | {mark}{seconds:.3f}{mark} | {seconds / t_analysis:.3f} |"

    print("## Diagnostics: .rrd and report vs analysis\n")
    print(f"`{args.log.name}`: {n} samples × {len(kept.inputs.signals.joint_names)} joints, "
          f"methods {', '.join(kept.options.methods)}; best of {repeats} alternating rounds.\n")
    run_ratio = best["run_rrd"] / best["run_plain"] - 1.0
    print("`legid-analyze` in this process (`legid.cli.run`: analysis, JSON, terminal summary; "
          "no interpreter start or imports):\n")
    print("| command | time [s] |")
    print("|---|---|")
    print(f"| `LOG --json OUT --no-rrd` | {best['run_plain']:.3f} |")
    print(f"| `LOG --json OUT --rrd OUT.rrd` | {best['run_rrd']:.3f} |")
    print(f"| **added by `--rrd`** | **{best['run_rrd'] - best['run_plain']:.3f} "
          f"({100 * run_ratio:.1f}%)** ({'within' if run_ratio <= BUDGET else 'OVER'} the "
          f"{BUDGET:.0%} budget) |\n")
    print("The parts, with `legid.pipeline.analyze` alone as the reference:\n")
    print("| step | time [s] | / analyze |")
    print("|---|---|---|")
    print(row("analyze", t_analysis))
    print(row("analyze + background .rrd (`--rrd`)", best["background"], bold=True))
    print(f"| **added by `--rrd`** | **{best['background'] - t_analysis:.3f}** | **{ratio:.3f}** "
          f"({'within' if ratio <= BUDGET else 'OVER'} the {BUDGET:.0%} budget) |")
    print(row("of which waiting for the writer after the analysis (`finish`)", best["tail"]))
    print(row("in process: analyze keeping predictions", best["keep"]))
    print(row("in process: write .rrd", best["write"]))
    print(row("in process: added (keeping − analyze + write)", in_process))
    print(row("predict torques again (re-evaluating every regressor)", best["again"]))
    if not args.no_report:
        print(row("write report (PNG + Markdown)", best["report"]))
    plain, with_rrd = best["cmd_plain"], best["cmd_rrd"]
    print(f"\nWhole commands: `legid-analyze LOG --json OUT --no-rrd` {plain:.2f} s, with "
          f"`--rrd` {with_rrd:.2f} s (+{100 * (with_rrd / plain - 1):.0f}%).\n")
    print(f".rrd size: {size_mb:.1f} MB ({size_mb / (n / kept.inputs.signals.rate_hz):.2f} MB per "
          "second of log).\n")
    _sizes([args.log, *args.size_log])
    return 0


def _sizes(logs: list[Path]) -> None:
    """The .rrd's size per second of log, decimated for display (the default) and at full
    rate (``--rrd-full-rate``); the budget is 0.5 MB per second of a realistic log."""
    print("| log | duration [s] | default .rrd [MB] | per s [MB/s] | full rate [MB] | per s "
          "[MB/s] | full / default |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for log in logs:
            analysis = analyze(log, AnalysisOptions(keep_predictions=True))
            t = analysis.inputs.recording.joints.t_ns
            duration = float(t[-1] - t[0]) * 1e-9
            light, full = Path(folder) / "light.rrd", Path(folder) / "full.rrd"
            write_rrd(analysis, light, force=True)
            write_rrd(analysis, full, force=True, full_rate=True)
            a, b = light.stat().st_size / 1e6, full.stat().st_size / 1e6
            print(f"| `{log.name}` | {duration:.1f} | {a:.2f} | {a / duration:.3f} | {b:.2f} | "
                  f"{b / duration:.3f} | {b / a:.1f} |")


if __name__ == "__main__":
    raise SystemExit(main())
