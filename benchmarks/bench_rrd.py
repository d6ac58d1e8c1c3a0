"""Cost of the diagnostics: writing the ``.rrd`` (and the static report) vs the analysis.

Side by side in one run on ``recordings/paper16_hang.mcap`` (4 s at 1 kHz, 16 joints, the four
methods): ``legid.pipeline.analyze``; then ``legid.predictions.predict_torques`` + ``write_rrd``
(the whole cost of ``--rrd``, predictions included); then ``write_report`` (``--report``, sharing
the predictions). Each is timed best-of-``repeats`` (1 with ``--quick``). Prints a Markdown
section with the times, the ratio rrd / analysis (the budget is ≤ 20%) and the file size.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from legid.diagnostics import write_rrd
from legid.pipeline import analyze
from legid.predictions import predict_torques

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "recordings" / "paper16_hang.mcap"
BUDGET = 0.20


def _best(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    best, out = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_rrd")
    parser.add_argument("--quick", action="store_true", help="one repeat instead of three")
    parser.add_argument("--log", type=Path, default=LOG)
    parser.add_argument("--no-report", action="store_true", help="skip the static report")
    args = parser.parse_args(argv)
    repeats = 1 if args.quick else 3
    t_analysis, analysis = _best(lambda: analyze(args.log), repeats)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "out.rrd"
        t_pred, predictions = _best(lambda: predict_torques(analysis), repeats)

        def rrd() -> None:
            write_rrd(analysis, out, force=True, predictions=predictions)

        t_write, _ = _best(rrd, repeats)
        size_mb = out.stat().st_size / 1e6
        t_report = float("nan")
        if not args.no_report:
            from legid.plots import write_report

            t_report, _ = _best(
                lambda: write_report(analysis, Path(folder) / "report", force=True,
                                     predictions=predictions), repeats)
    n = analysis.signals.t_s.shape[0]
    t_rrd = t_pred + t_write
    ratio = t_rrd / t_analysis
    print("## Diagnostics: .rrd and report vs analysis\n")
    print(f"`{args.log.name}`: {n} samples × {len(analysis.signals.joint_names)} joints, "
          f"methods {', '.join(analysis.options.methods)}; best of {repeats}.\n")
    print("| step | time [s] | / analysis |")
    print("|---|---|---|")
    print(f"| analyze | {t_analysis:.3f} | 1 |")
    print(f"| predict torques (whole log) | {t_pred:.3f} | {t_pred / t_analysis:.3f} |")
    print(f"| write .rrd | {t_write:.3f} | {t_write / t_analysis:.3f} |")
    print(f"| **--rrd total** | **{t_rrd:.3f}** | **{ratio:.3f}** "
          f"({'within' if ratio <= BUDGET else 'OVER'} the {BUDGET:.0%} budget) |")
    if not args.no_report:
        print(f"| write report (PNG + Markdown) | {t_report:.3f} | {t_report / t_analysis:.3f} |")
    print(f"\n.rrd size: {size_mb:.1f} MB ({size_mb / (n / analysis.signals.rate_hz):.2f} MB per "
          "second of log).")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
