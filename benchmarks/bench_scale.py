"""Scale of ``legid-analyze``: a 1-minute and a 10-minute 16-joint 1 kHz ``realistic`` hang log.

Both logs are recorded into a temporary folder with ``recorder.scenarios.record`` (seed 1), then
each is analyzed by ``legid-analyze LOG --json OUT --no-rrd --quiet`` (every limb, every
method) in its own child process, which reports its own wall time and peak resident memory
(``VmHWM`` of ``/proc/self/status``). Targets (issue 5): time ratio ≤ 12× for 10×
the duration, peak memory < 2 GB.

The child runs under an address-space limit (``RLIMIT_AS``, :data:`MEMORY_LIMIT_GIB`) so that
a run that would need far more memory than the target fails fast with ``MemoryError`` instead
of exhausting a shared machine; such a run is reported as failed, with the limit.

``--quick``: 10 s and 100 s logs instead of 60 s and 600 s.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from recorder.scenarios import ScenarioConfig, record

#: Address-space limit of each analysis child [GiB]: 4× the 2 GB target, below the machine's RAM.
MEMORY_LIMIT_GIB = 8.0
TARGET_RATIO = 12.0
TARGET_PEAK_GB = 2.0
#: The hour-long log of issue 8 (full run only): analyzed once, under a larger limit.
HOUR_S = 3600.0
HOUR_LIMIT_GIB = 16.0
#: Analyses of each log; the fastest counts (shared machines are noisy).
REPEATS = 3


def _peak_rss_bytes() -> int:
    """This process's peak resident set size [bytes], from ``VmHWM``.

    Not ``getrusage(RUSAGE_SELF).ru_maxrss``: Linux carries that high-water mark over ``execve``
    from the forked copy of the parent, so a child started after the parent held a 10-minute
    recording in memory reported the parent's 3.4 GB instead of its own 1.3 GB.
    """
    with open("/proc/self/status", encoding="ascii") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux


def _worker(log: str, out: str, limit_gib: float) -> int:
    """Child: analyze ``log`` with the CLI and print {"wall_s", "peak_rss_gb", "rc", "error"}."""
    limit = int(limit_gib * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    # Imports (pinocchio among them) are not timed.
    import legid.pipeline
    import legid.report  # noqa: F401
    from legid.cli import run

    start = time.perf_counter()
    error = None
    try:
        rc = run([log, "--json", out, "--no-rrd", "--force", "--quiet"])
    except MemoryError:
        rc, error = 1, f"MemoryError under a {limit_gib:g} GiB address-space limit"
    wall = time.perf_counter() - start
    peak_gb = _peak_rss_bytes() / 1e9
    print(json.dumps({"wall_s": wall, "peak_rss_gb": peak_gb, "rc": rc, "error": error}))
    return 0


def _analyze_in_child(
    log: Path, out: Path, limit_gib: float = MEMORY_LIMIT_GIB
) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "benchmarks.bench_scale", "--worker", str(log), str(out),
           str(limit_gib)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False,
                          cwd=Path(__file__).resolve().parents[1])
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        return {"wall_s": float("nan"), "peak_rss_gb": float("nan"), "rc": proc.returncode,
                "error": (proc.stderr.strip().splitlines() or ["(no output)"])[-1]}
    result: dict[str, Any] = json.loads(lines[-1])
    if result["rc"] != 0 and result["error"] is None:
        result["error"] = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
    return result


def _hour_row(tmp: Path) -> tuple[float, float, float, dict[str, Any]]:
    """Record and analyze the hour-long log once; the log is deleted afterwards (1.9 GB)."""
    log = tmp / f"hang_realistic_{HOUR_S:g}s.mcap"
    start = time.perf_counter()
    record(ScenarioConfig(scenario="hang", profile="realistic", seed=1, duration_s=HOUR_S), log)
    record_s = time.perf_counter() - start
    print(f"recorded {log.name} in {record_s:.0f} s", file=sys.stderr, flush=True)
    result = _analyze_in_child(log, tmp / f"{log.stem}.json", HOUR_LIMIT_GIB)
    print(f"analyzed {log.name}: {result}", file=sys.stderr, flush=True)
    size = log.stat().st_size / 1e6
    log.unlink()
    return HOUR_S, size, record_s, result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_scale",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="10 s and 100 s logs (the full run: 1, 10 and 60 minutes)")
    parser.add_argument("--worker", nargs=3, metavar=("LOG", "OUT", "LIMIT_GIB"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return _worker(args.worker[0], args.worker[1], float(args.worker[2]))
    durations = (10.0, 100.0) if args.quick else (60.0, 600.0)
    rows = []
    with tempfile.TemporaryDirectory(prefix="legid-bench-scale-") as tmp:
        logs, record_times = [], []
        for duration in durations:
            log = Path(tmp) / f"hang_realistic_{duration:g}s.mcap"
            start = time.perf_counter()
            record(ScenarioConfig(scenario="hang", profile="realistic", seed=1,
                                  duration_s=duration), log)
            record_times.append(time.perf_counter() - start)
            print(f"recorded {log.name} in {record_times[-1]:.0f} s", file=sys.stderr, flush=True)
            logs.append(log)
        # Short and long analyses alternate, REPEATS times each, and the fastest of each counts:
        # the two are measured side by side under the same load.
        results: list[list[dict[str, Any]]] = [[], []]
        for _ in range(REPEATS):
            for i, log in enumerate(logs):
                results[i].append(_analyze_in_child(log, Path(tmp) / f"{log.stem}.json"))
                print(f"analyzed {log.name}: {results[i][-1]}", file=sys.stderr, flush=True)
        for duration, log, record_s, runs in zip(durations, logs, record_times, results,
                                                 strict=True):
            ok = [r for r in runs if r["rc"] == 0]
            best = min(ok, key=lambda r: float(r["wall_s"])) if ok else runs[-1]
            rows.append((duration, log.stat().st_size / 1e6, record_s, best))
        hour = None if args.quick else _hour_row(Path(tmp))
    lines = [
        "## Scale: `legid-analyze` on long `realistic` hang logs (16 joints, 1 kHz)",
        "",
        f"`python -m benchmarks.bench_scale{' --quick' if args.quick else ''}`; each analysis "
        "(`legid-analyze LOG --json OUT --no-rrd`, every limb and method) in its own process "
        f"under a {MEMORY_LIMIT_GIB:g} GiB address-space limit; best of {REPEATS}, the two "
        "logs alternating.",
        "",
        "| log | file [MB] | record [s] | analyze [s] | peak RSS [GB] | result |",
        "|---|---|---|---|---|---|",
    ]
    for duration, size, record_s, r in rows:
        status = "ok" if r["rc"] == 0 else f"failed: {r['error']}"
        lines.append(f"| {duration:g} s | {size:.0f} | {record_s:.0f} | "
                     f"{float(r['wall_s']):.1f} | {float(r['peak_rss_gb']):.2f} | {status} |")
    (_, _, _, short), (_, _, _, long) = rows
    ratio = float(long["wall_s"]) / float(short["wall_s"])
    peak = max(float(short["peak_rss_gb"]), float(long["peak_rss_gb"]))
    ok = short["rc"] == 0 and long["rc"] == 0
    lines += [
        "",
        f"Time ratio for {durations[1] / durations[0]:g}× the duration: "
        + (f"{ratio:.1f}× (target ≤ {TARGET_RATIO:g}×: "
           f"{'met' if ratio <= TARGET_RATIO else 'missed'})" if ok
           else "not measured (a run failed)")
        + "; peak memory: "
        + (f"{peak:.2f} GB (target < {TARGET_PEAK_GB:g} GB: "
           f"{'met' if peak < TARGET_PEAK_GB else 'missed'})" if ok
           else f"over the {MEMORY_LIMIT_GIB:g} GiB limit (target < {TARGET_PEAK_GB:g} GB: missed)")
        + ".",
    ]
    if hour is not None:
        _, size, record_s, r = hour
        ten = rows[1][3]
        if r["rc"] == 0 and ten["rc"] == 0:
            growth = float(r["wall_s"]) / float(ten["wall_s"])
            memory = float(r["peak_rss_gb"]) / float(ten["peak_rss_gb"])
            lines += [
                "",
                f"The {HOUR_S / 60:g}-minute log ({size:.0f} MB, recorded in {record_s:.0f} s; "
                f"analyzed once under a {HOUR_LIMIT_GIB:g} GiB limit): {float(r['wall_s']):.0f} s, "
                f"peak {float(r['peak_rss_gb']):.2f} GB; for {HOUR_S / durations[1]:g}× the "
                f"10-minute duration, {growth:.1f}× the time and {memory:.1f}× the memory "
                "(linear growth).",
            ]
        else:
            lines += ["", f"The {HOUR_S / 60:g}-minute log failed: {r['error']}."]
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
