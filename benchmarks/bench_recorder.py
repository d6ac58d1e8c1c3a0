"""Recorder speed: real-time factor of ``hang``, ``shake`` and ``trot`` (paper16, 1 kHz), and of
writing; with ``--robots``, one row per robot (``benchmarks/recorder_robots.py``).

Runs side by side in one process, best of ``repeats``: ``simulate`` (PyBullet loop, sensors,
truth) for ``hang``, ``shake`` and ``trot``, and ``record`` (the same plus the MCAP file). The
real-time factor is simulated seconds per second, on the wall clock and on the CPU time of the
process (a loaded shared machine inflates the wall clock several times; targets: at least 20x for
``hang``, 2x for ``trot``, issue 15 item 5). With ``--memory MINUTES...``, the peak memory of
long realistic hangs, each in a fresh process (target: 60 minutes in under 1 GB).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from recorder.scenarios import ScenarioConfig, record, simulate


def _best(fn: Callable[[], object], repeats: int) -> float:
    return _best_wall_cpu(fn, repeats)[0]


def _best_wall_cpu(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Best wall-clock and best CPU time [s] of ``repeats`` runs (CPU time: what the process
    used, which a loaded shared machine does not inflate as much as the wall clock)."""
    wall, cpu = float("inf"), float("inf")
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    return wall, cpu


_MEASURE = """
import resource, sys, time
from pathlib import Path
from recorder.scenarios import ScenarioConfig, record, simulate
mode, minutes, out = sys.argv[1], float(sys.argv[2]), Path(sys.argv[3])
config = ScenarioConfig(scenario="hang", profile="realistic", duration_s=60.0 * minutes)
start = time.perf_counter()
if mode == "record":
    record(config, out, force=True)
else:
    simulate(config)
wall = time.perf_counter() - start
size = out.stat().st_size if out.exists() else 0
print(wall, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, size)
"""


def memory_rows(minutes: list[float]) -> str:
    """Peak memory of a realistic paper16 hang recorded to a file (streamed) for each duration
    [min], each in a fresh process; and of ``simulate`` (everything in memory) for the shortest."""
    import subprocess
    import sys

    lines = ["| recording | how | wall [s] | real-time factor | peak RSS [MB] | file [MB] |",
             "|---|---|---|---|---|---|"]
    runs = [("record", m) for m in minutes] + [("simulate", min(minutes))]
    with tempfile.TemporaryDirectory() as tmp:
        for mode, m in runs:
            out = Path(tmp) / "hang.mcap"
            done = subprocess.run([sys.executable, "-c", _MEASURE, mode, str(m), str(out)],
                                  check=True, capture_output=True, text=True)
            wall, rss, size = (float(x) for x in done.stdout.split())
            how = "record (streamed MCAP)" if mode == "record" else "simulate (in memory)"
            lines.append(f"| {m:g} min realistic hang | {how} | {wall:.0f} | "
                         f"{60 * m / wall:.1f}x | {rss / 1e6:.0f} | "
                         f"{size / 1e6:.0f} |" if size else
                         f"| {m:g} min realistic hang | {how} | {wall:.0f} | "
                         f"{60 * m / wall:.1f}x | {rss / 1e6:.0f} | - |")
            out.unlink(missing_ok=True)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Measure and print a Markdown section."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="4 s recordings, 2 repeats")
    parser.add_argument("--robots", action="store_true",
                        help="one row per robot (hang, shake, trot, contact forces) instead")
    parser.add_argument("--robot", action="append", help="with --robots: only this robot")
    parser.add_argument("--trot-only", action="store_true",
                        help="with --robots: only the trot and its contact sum")
    parser.add_argument("--memory", type=float, nargs="+", metavar="MINUTES",
                        help="peak memory of realistic hangs of these durations [min] instead "
                        "(issue 15: 60 min in < 1 GB)")
    args = parser.parse_args(argv)
    if args.memory:
        print(memory_rows(args.memory))
        return 0
    if args.robots:
        from benchmarks.recorder_robots import run

        print(run(args.robot, args.quick, args.trot_only))
        return 0
    duration = 4.0 if args.quick else 16.0
    repeats = 2 if args.quick else 3
    rows = []
    cpu: dict[str, float] = {}
    record_cpu: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for scenario in ("hang", "shake", "trot"):
            config = ScenarioConfig(scenario=scenario, duration_s=duration)
            sim_time, sim_cpu = _best_wall_cpu(lambda c=config: simulate(c), repeats)
            cpu[scenario] = sim_cpu
            out = Path(tmp) / f"{scenario}.mcap"
            rec_time, record_cpu[scenario] = _best_wall_cpu(
                lambda c=config, o=out: record(c, o, force=True), repeats)
            size_mb = out.stat().st_size / 1e6
            rows.append((scenario, sim_time, rec_time, size_mb))
    print("## Recorder (`benchmarks/bench_recorder.py`)\n")
    print(f"paper16, 16 joints, 1 kHz joints and IMU, {duration:.0f} s simulated, ideal profile, "
          f"best of {repeats}.\n")
    print("| scenario | simulate [s] | real-time factor | simulate + write MCAP [s] | "
          "real-time factor | file [MB] |")
    print("|---|---|---|---|---|---|")
    for scenario, sim_time, rec_time, size_mb in rows:
        print(f"| {scenario} | {sim_time:.2f} | {duration / sim_time:.0f}x | {rec_time:.2f} | "
              f"{duration / rec_time:.0f}x | {size_mb:.1f} |")
    hang, shake = rows[0], rows[1]

    def factors(times: dict[str, float]) -> str:
        return ", ".join(f"{name} {duration / value:.1f}x" for name, value in times.items())

    print(f"\nReal-time factor on CPU time: simulate {factors(cpu)}; record "
          f"{factors(record_cpu)}; load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores during the run.")
    trot_ratio = duration / record_cpu["trot"]
    print(f"\ntrot (record, CPU time): {trot_ratio:.2f}x real time, target 2x: "
          f"{'met' if trot_ratio >= 2.0 else 'missed'}.")
    print(f"\ntrot / hang simulate time: {rows[2][1] / hang[1]:.2f} (ground contacts and the "
          "whole-body controller at every step).")
    print(f"\nshake / hang simulate time: {shake[1] / hang[1]:.2f} (the moving constraint and "
          "its stiffer solve); writing adds "
          f"{(hang[2] - hang[1]) / hang[1] * 100:.0f}% to hang.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
