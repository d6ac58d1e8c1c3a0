"""Scale of ``legid-analyze``: 1-, 10- and 60-minute 16-joint 1 kHz ``realistic`` hang logs,
analyzed whole and block by block (``--stream``).

The logs are recorded into a temporary folder with ``recorder.scenarios.record`` (seed 1), then
each is analyzed by ``legid-analyze LOG --json OUT --no-rrd --quiet --stream MODE`` (every limb,
every method) in its own child process, which reports its own wall time and peak resident
memory (``VmHWM`` of ``/proc/self/status``), and, from the JSON, direct's median |error| / σ
against the truth and its worst held-out torque error (relative to the torque RMS), so that a
faster or leaner run that answers worse shows it.

- Whole-log analysis (``--stream off``), 1 and 10 minutes (issue 5): time ratio ≤ 12× for 10×
  the duration, peak memory < 2 GB.
- Streamed analysis (``--stream on``), 10 and 60 minutes (issue 8): bounded memory (the
  60-minute peak against the 10-minute one) and a time linear in the duration. The hour-long
  log is analyzed whole once too, for the memory it needs without streaming.

Children run under an address-space limit (``RLIMIT_AS``) so that a run that would need far
more memory fails fast with ``MemoryError`` instead of exhausting a shared machine; such a run
is reported as failed, with the limit. Short and long runs alternate, the fastest of
:data:`REPEATS` counts (shared machines are noisy).

``--quick``: 10 s and 100 s logs, no hour.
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

import numpy as np

from recorder.scenarios import ScenarioConfig, record

#: Address-space limit of each analysis child [GiB]: 4× the 2 GB target, below the machine's RAM.
MEMORY_LIMIT_GIB = 8.0
TARGET_RATIO = 12.0
TARGET_PEAK_GB = 2.0
#: The hour-long log of issue 8 (full run only).
HOUR_S = 3600.0
HOUR_LIMIT_GIB = 16.0
#: Analyses of each short log; the fastest counts (shared machines are noisy).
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


def _worker(log: str, out: str, limit_gib: float, stream: str) -> int:
    """Child: analyze ``log`` with the CLI and print {"wall_s", "peak_rss_gb", "rc", "error"}."""
    limit = int(limit_gib * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    # Imports (pinocchio among them) are not timed.
    import legid.pipeline
    import legid.report
    import legid.streaming  # noqa: F401
    from legid.cli import run

    start = time.perf_counter()
    error = None
    try:
        rc = run([log, "--json", out, "--no-rrd", "--force", "--quiet", "--stream", stream])
    except MemoryError:
        rc, error = 1, f"MemoryError under a {limit_gib:g} GiB address-space limit"
    wall = time.perf_counter() - start
    peak_gb = _peak_rss_bytes() / 1e9
    print(json.dumps({"wall_s": wall, "peak_rss_gb": peak_gb, "rc": rc, "error": error}))
    return 0


def _quality(document: dict[str, Any]) -> tuple[float, float]:
    """direct's median |estimate − truth| / σ and worst held-out error / torque RMS."""
    z, holdout = [], []
    for limb in document["limbs"].values():
        direct = limb["methods"]["direct"]
        truth = [p["true"] for p in limb["base_parameters"]]
        for est, se, true in zip(direct["estimates"], direct["std_errors"], truth, strict=True):
            if est is not None and se and true is not None:
                z.append(abs(est - true) / se)
        holdout += [h for h in direct.get("holdout_relative") or [] if h is not None]
    return float(np.median(z)), float(max(holdout))


def _analyze_in_child(
    log: Path, out: Path, stream: str, limit_gib: float = MEMORY_LIMIT_GIB
) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "benchmarks.bench_scale", "--worker", str(log), str(out),
           str(limit_gib), stream]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False,
                          cwd=Path(__file__).resolve().parents[1])
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        return {"wall_s": float("nan"), "peak_rss_gb": float("nan"), "rc": proc.returncode,
                "error": (proc.stderr.strip().splitlines() or ["(no output)"])[-1]}
    result: dict[str, Any] = json.loads(lines[-1])
    if result["rc"] != 0 and result["error"] is None:
        result["error"] = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
    if result["rc"] == 0:
        result["median_z"], result["holdout"] = _quality(json.loads(out.read_text()))
    print(f"analyzed {log.name} (--stream {stream}): {result}", file=sys.stderr, flush=True)
    return result


def _record(tmp: Path, duration: float) -> tuple[Path, float]:
    log = tmp / f"hang_realistic_{duration:g}s.mcap"
    start = time.perf_counter()
    record(ScenarioConfig(scenario="hang", profile="realistic", seed=1, duration_s=duration), log)
    seconds = time.perf_counter() - start
    print(f"recorded {log.name} in {seconds:.0f} s", file=sys.stderr, flush=True)
    return log, seconds


def _label(duration: float) -> str:
    return f"{duration / 60:g} min" if duration >= 60 else f"{duration:g} s"


def _best(runs: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in runs if r["rc"] == 0]
    return min(ok, key=lambda r: float(r["wall_s"])) if ok else runs[-1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_scale",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="10 s and 100 s logs (the full run: 1, 10 and 60 minutes)")
    parser.add_argument("--worker", nargs=4, metavar=("LOG", "OUT", "LIMIT_GIB", "STREAM"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return _worker(args.worker[0], args.worker[1], float(args.worker[2]), args.worker[3])
    short, long = (10.0, 100.0) if args.quick else (60.0, 600.0)
    rows: list[tuple[float, float, float, str, dict[str, Any]]] = []
    with tempfile.TemporaryDirectory(prefix="legid-bench-scale-") as tmp_name:
        tmp = Path(tmp_name)
        logs = {d: _record(tmp, d) for d in (short, long)}
        # (log, mode) pairs alternate, REPEATS times each; the fastest of each counts.
        pairs = [(short, "off"), (long, "off"), (long, "on")]
        runs: dict[tuple[float, str], list[dict[str, Any]]] = {p: [] for p in pairs}
        for _ in range(REPEATS):
            for duration, mode in pairs:
                log = logs[duration][0]
                runs[(duration, mode)].append(
                    _analyze_in_child(log, tmp / f"{log.stem}_{mode}.json", mode))
        for duration, mode in pairs:
            log, record_s = logs[duration]
            rows.append((duration, log.stat().st_size / 1e6, record_s, mode,
                         _best(runs[(duration, mode)])))
        if not args.quick:
            for log, _ in logs.values():  # 0.3 GB; the hour's log is 1.9 GB
                log.unlink()
            hour, record_s = _record(tmp, HOUR_S)
            size = hour.stat().st_size / 1e6
            for mode in ("on", "off"):
                rows.append((HOUR_S, size, record_s, mode, _analyze_in_child(
                    hour, tmp / f"{hour.stem}_{mode}.json", mode, HOUR_LIMIT_GIB)))
    print(_report(rows, short, long, args.quick))
    return 0


def _report(rows: list[tuple[float, float, float, str, dict[str, Any]]], short: float,
            long: float, quick: bool) -> str:
    lines = [
        "## Scale: `legid-analyze` on long `realistic` hang logs (16 joints, 1 kHz)",
        "",
        f"`python -m benchmarks.bench_scale{' --quick' if quick else ''}`; each analysis "
        "(`legid-analyze LOG --json OUT --no-rrd --stream MODE`, every limb and method) in its "
        f"own process under a {MEMORY_LIMIT_GIB:g} GiB address-space limit "
        f"({HOUR_LIMIT_GIB:g} GiB for the hour); short logs: best of {REPEATS}, alternating; "
        "the hour: once per mode. Quality: direct's median |estimate − truth| / σ over all "
        "limbs, and its worst held-out torque error / torque RMS.",
        "",
        "| log | file [MB] | record [s] | mode | analyze [s] | peak RSS [GB] | direct median "
        "z | direct worst held-out | result |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    by = {(d, m): r for d, _, _, m, r in rows}
    for duration, size, record_s, mode, r in rows:
        status = "ok" if r["rc"] == 0 else f"failed: {r['error']}"
        quality = (f"{r['median_z']:.2f} | {100 * r['holdout']:.1f} %" if r["rc"] == 0
                   else "- | -")
        label = "whole" if mode == "off" else "streamed"
        lines.append(f"| {_label(duration)} | {size:.0f} | {record_s:.0f} | {label} | "
                     f"{float(r['wall_s']):.1f} | {float(r['peak_rss_gb']):.2f} | {quality} | "
                     f"{status} |")

    def ok(*keys: tuple[float, str]) -> bool:
        return all(k in by and by[k]["rc"] == 0 for k in keys)

    lines.append("")
    if ok((short, "off"), (long, "off")):
        a, b = by[(short, "off")], by[(long, "off")]
        ratio = float(b["wall_s"]) / float(a["wall_s"])
        peak = max(float(a["peak_rss_gb"]), float(b["peak_rss_gb"]))
        lines.append(
            f"- Whole log, {long / short:g}× the duration: {ratio:.1f}× the time (target ≤ "
            f"{TARGET_RATIO:g}×: {'met' if ratio <= TARGET_RATIO else 'missed'}); peak "
            f"{peak:.2f} GB (target < {TARGET_PEAK_GB:g} GB: "
            f"{'met' if peak < TARGET_PEAK_GB else 'missed'}).")
    if ok((long, "off"), (long, "on")):
        a, b = by[(long, "off")], by[(long, "on")]
        lines.append(
            f"- {_label(long)}, streamed against whole: "
            f"{float(b['wall_s']) / float(a['wall_s']):.2f}× the time, "
            f"{float(b['peak_rss_gb']) / float(a['peak_rss_gb']):.2f}× the memory.")
    if ok((long, "on"), (HOUR_S, "on")):
        a, b = by[(long, "on")], by[(HOUR_S, "on")]
        lines.append(
            f"- Streamed, {HOUR_S / long:g}× the duration ({_label(long)} → {_label(HOUR_S)}"
            f"): {float(b['wall_s']) / float(a['wall_s']):.2f}× the time (linear: "
            f"{HOUR_S / long:g}×), {float(b['peak_rss_gb']) / float(a['peak_rss_gb']):.2f}× the "
            f"peak memory ({float(b['peak_rss_gb']):.2f} GB: bounded).")
    if ok((HOUR_S, "on"), (HOUR_S, "off")):
        a, b = by[(HOUR_S, "off")], by[(HOUR_S, "on")]
        lines.append(
            f"- The hour whole needs {float(a['peak_rss_gb']):.2f} GB and "
            f"{float(a['wall_s']):.0f} s; streamed {float(b['peak_rss_gb']):.2f} GB and "
            f"{float(b['wall_s']):.0f} s.")
    elif (HOUR_S, "off") in by and by[(HOUR_S, "off")]["rc"] != 0:
        lines.append(f"- The hour whole failed: {by[(HOUR_S, 'off')]['error']}.")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
