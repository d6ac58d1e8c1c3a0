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
- The regressor floor (issue 18): a 2-minute log analyzed with the defaults (``--stream
  auto``: whole) against the rigid-body work it cannot avoid, one pinocchio joint-torque
  regressor of the whole robot (free flyer, every joint) per sample, single thread, timed in
  its own child process alternating with the analyses (:func:`_floor_worker`). Targets: ≤ 4×
  (goal 2×); the 60-minute log streamed in ≤ 100 s.

Children run under an address-space limit (``RLIMIT_AS``) so that a run that would need far
more memory fails fast with ``MemoryError`` instead of exhausting a shared machine; such a run
is reported as failed, with the limit. Short and long runs alternate, the fastest of
:data:`REPEATS` counts (shared machines are noisy).

``--quick``: 10 s and 100 s logs, the floor on the 100 s one, no hour. ``--floor``: only the
2-minute log and its floor. ``--hour-log PATH``: analyze that recording (seed 1, realistic
hang, 3600 s, e.g. ``legid-record --profile realistic --duration 3600 --seed 1``) instead of
recording the hour.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from legid.parallel import default_jobs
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
#: The log compared with its regressor floor [s], and the targets (issue 18).
FLOOR_S = 120.0
TARGET_FLOOR_RATIO = 4.0
GOAL_FLOOR_RATIO = 2.0
TARGET_HOUR_S = 100.0


#: The children's environment: single-threaded BLAS, as ``legid-analyze`` sets it
#: (``legid/_blas.py``; this module imports numpy before the CLI could).
_CLI_ENV = {**os.environ, **{v: os.environ.get(v, "1") for v in
                             ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}}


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

    start, cpu = time.perf_counter(), time.process_time()
    error = None
    try:
        mode, _, jobs = stream.partition(":")  # "auto:1": --stream auto --jobs 1
        rc = run([log, "--json", out, "--no-rrd", "--force", "--quiet", "--stream", mode,
                  *(["--jobs", jobs] if jobs else [])])
    except MemoryError:
        rc, error = 1, f"MemoryError under a {limit_gib:g} GiB address-space limit"
    wall = time.perf_counter() - start
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = time.process_time() - cpu + children.ru_utime + children.ru_stime  # + the workers
    peak_gb = _peak_rss_bytes() / 1e9
    # The limbs' forked workers (--jobs): the largest one's peak (its pages shared with this
    # process at the fork counted once more).
    workers_gb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024 / 1e9
    print(json.dumps({"wall_s": wall, "cpu_s": cpu, "peak_rss_gb": peak_gb,
                      "worker_rss_gb": workers_gb, "rc": rc, "error": error}))
    return 0


def _floor_worker(log: str) -> int:
    """Child: time one ``pin.computeJointTorqueRegressor`` of the whole free-flyer robot per
    joint sample of ``log`` (its q, q̇, a q̈ of the same size; reading not timed), and print
    {"wall_s", "rc", "samples"}."""
    import pinocchio as pin

    from legid.io import read_recording
    from legid.model import RobotModel

    recording = read_recording(log)
    assert recording.urdf is not None
    model = RobotModel.from_urdf(recording.urdf).free_flyer_model()
    data = model.createData()
    joints = recording.joints
    velocity = (joints.velocity if joints.velocity is not None
                else np.gradient(joints.position, 1e-3, axis=0))
    n = joints.position.shape[0]
    q = np.tile(pin.neutral(model), (n, 1))
    v, a = np.zeros((n, model.nv)), np.zeros((n, model.nv))
    a[:, 2] = 9.80665
    for k, name in enumerate(joints.names):
        joint = model.joints[model.getJointId(name)]
        q[:, joint.idx_q] = joints.position[:, k]
        v[:, joint.idx_v] = velocity[:, k]
        a[:, joint.idx_v] = np.gradient(velocity[:, k], 1e-3)
    start, cpu = time.perf_counter(), time.process_time()
    for i in range(n):
        pin.computeJointTorqueRegressor(model, data, q[i], v[i], a[i])
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    print(json.dumps({"wall_s": wall, "cpu_s": cpu, "rc": 0, "samples": n}))
    return 0


def _floor_in_child(log: Path) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "benchmarks.bench_scale", "--floor-worker", str(log)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, env=_CLI_ENV,
                          cwd=Path(__file__).resolve().parents[1])
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        return {"wall_s": float("nan"), "rc": proc.returncode,
                "error": (proc.stderr.strip().splitlines() or ["(no output)"])[-1]}
    result: dict[str, Any] = json.loads(lines[-1])
    print(f"floor of {log.name}: {result}", file=sys.stderr, flush=True)
    return result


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
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, env=_CLI_ENV,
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
                        help="10 s and 100 s logs (the full run: 1, 2, 10 and 60 minutes)")
    parser.add_argument("--floor", action="store_true",
                        help="only the 2-minute log against its regressor floor")
    parser.add_argument("--repeats", type=int, default=REPEATS,
                        help=f"analyses of each short log, the fastest counts (default {REPEATS})")
    parser.add_argument("--floor-log", type=Path, default=None,
                        help="with --floor: an existing 120 s realistic hang recording (seed 1)")
    parser.add_argument("--hour", action="store_true",
                        help="only the hour, streamed (with --hour-log: that recording)")
    parser.add_argument("--hour-log", type=Path, default=None,
                        help="an existing 3600 s realistic hang recording (seed 1) to analyze")
    parser.add_argument("--worker", nargs=4, metavar=("LOG", "OUT", "LIMIT_GIB", "STREAM"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--floor-worker", metavar="LOG", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return _worker(args.worker[0], args.worker[1], float(args.worker[2]), args.worker[3])
    if args.floor_worker:
        return _floor_worker(args.floor_worker)
    short, long = (10.0, 100.0) if args.quick else (60.0, 600.0)
    floor_s = long if args.quick else FLOOR_S
    rows: list[tuple[float, float, float, str, dict[str, Any]]] = []
    floors: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="legid-bench-scale-") as tmp_name:
        tmp = Path(tmp_name)
        if args.hour:
            return _hour_only(tmp, args.hour_log)
        durations = (floor_s,) if args.floor else tuple(sorted({short, floor_s, long}))
        logs = {d: ((args.floor_log, float("nan")) if args.floor and args.floor_log
                    else _record(tmp, d)) for d in durations}
        # (log, mode) pairs and the floor alternate, REPEATS times each; the fastest counts.
        pairs = ([] if args.floor else [(short, "off"), (long, "off"), (long, "on")])
        pairs += [(floor_s, "auto"), (floor_s, "auto:1")]
        runs: dict[tuple[float, str], list[dict[str, Any]]] = {p: [] for p in pairs}
        for _ in range(args.repeats):
            floors.append(_floor_in_child(logs[floor_s][0]))
            for duration, mode in pairs:
                log = logs[duration][0]
                runs[(duration, mode)].append(
                    _analyze_in_child(log, tmp / f"{log.stem}_{mode}.json", mode))
        for duration, mode in pairs:
            log, record_s = logs[duration]
            rows.append((duration, log.stat().st_size / 1e6, record_s, mode,
                         _best(runs[(duration, mode)])))
        if not args.quick and not args.floor:
            for log, _ in logs.values():  # 0.4 GB; the hour's log is 1.9 GB
                log.unlink()
            if args.hour_log is not None:
                hour, record_s = args.hour_log, float("nan")
            else:
                hour, record_s = _record(tmp, HOUR_S)
            size = hour.stat().st_size / 1e6
            for mode in ("on", "off"):
                rows.append((HOUR_S, size, record_s, mode, _analyze_in_child(
                    hour, tmp / f"{hour.stem}_{mode}.json", mode, HOUR_LIMIT_GIB)))
    print(_report(rows, short, long, args.quick, (floor_s, _best(floors)),
                  " --floor" if args.floor else " --quick" if args.quick else "",
                  args.repeats))
    return 0


def _hour_only(tmp: Path, hour_log: Path | None) -> int:
    """The hour streamed once (``--hour``), against its target."""
    hour = hour_log if hour_log else _record(tmp, HOUR_S)[0]
    r = _analyze_in_child(hour, tmp / "hour_on.json", "on", HOUR_LIMIT_GIB)
    print(f"- The hour streamed (`python -m benchmarks.bench_scale --hour`): "
          f"{float(r['wall_s']):.0f} s, peak {float(r['peak_rss_gb']):.2f} GB, direct median z "
          f"{r.get('median_z', float('nan')):.2f}, worst held-out "
          f"{100 * r.get('holdout', float('nan')):.1f} % (target ≤ {TARGET_HOUR_S:g} s: "
          f"{'met' if r['rc'] == 0 and float(r['wall_s']) <= TARGET_HOUR_S else 'missed'}).")
    return 0


def _report(rows: list[tuple[float, float, float, str, dict[str, Any]]], short: float,
            long: float, quick: bool, floor: tuple[float, dict[str, Any]], flags: str,
            repeats: int = REPEATS) -> str:
    lines = [
        "## Scale: `legid-analyze` on long `realistic` hang logs (16 joints, 1 kHz)",
        "",
        f"`python -m benchmarks.bench_scale{flags}`; each analysis "
        "(`legid-analyze LOG --json OUT --no-rrd --stream MODE`, every limb and method) in its "
        f"own process under a {MEMORY_LIMIT_GIB:g} GiB address-space limit "
        f"({HOUR_LIMIT_GIB:g} GiB for the hour); short logs: best of {repeats}, alternating; "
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
        label = {"off": "whole", "on": "streamed", "auto": "default (whole)",
                 "auto:1": "default, `--jobs 1`"}[mode]
        worker = float(r.get("worker_rss_gb") or 0.0)
        peak_text = f"{float(r['peak_rss_gb']):.2f}" + (f" (+{worker:.2f} per worker)"
                                                         if worker > 0.05 else "")
        lines.append(f"| {_label(duration)} | {size:.0f} | {record_s:.0f} | {label} | "
                     f"{float(r['wall_s']):.1f} | {peak_text} | {quality} | "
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
    if ok((HOUR_S, "on")):
        wall = float(by[(HOUR_S, "on")]["wall_s"])
        lines.append(f"- The hour streamed: {wall:.0f} s (target ≤ {TARGET_HOUR_S:g} s: "
                     f"{'met' if wall <= TARGET_HOUR_S else 'missed'}).")
    floor_s, best = floor
    if ok((floor_s, "auto")) and best["rc"] == 0:
        analysis = float(by[(floor_s, "auto")]["wall_s"])
        ratio = analysis / float(best["wall_s"])
        verdict = ("met, goal met" if ratio <= GOAL_FLOOR_RATIO else
                   "met, goal missed" if ratio <= TARGET_FLOOR_RATIO else "missed")
        lines.append(
            f"- Regressor floor of the {_label(floor_s)} log (one pinocchio joint-torque "
            f"regressor of the whole robot per sample, {best['samples']} samples, single "
            f"thread, best of {repeats} alternating with the analyses): "
            f"{float(best['wall_s']):.2f} s; the analysis with the defaults {analysis:.2f} s = "
            f"{ratio:.2f}× the floor (target ≤ {TARGET_FLOOR_RATIO:g}×, goal "
            f"{GOAL_FLOOR_RATIO:g}×: {verdict}).")
        if "cpu_s" in best and "cpu_s" in by[(floor_s, "auto")]:
            cpu = float(by[(floor_s, "auto")]["cpu_s"])
            lines.append(f"- CPU time (every process of the analysis; on a loaded machine the "
                         f"robust figure): {cpu:.1f} s against the floor's "
                         f"{float(best['cpu_s']):.2f} s = {cpu / float(best['cpu_s']):.2f}×.")
        if ok((floor_s, "auto:1")):
            serial = float(by[(floor_s, "auto:1")]["wall_s"])
            lines.append(f"- The same with `--jobs 1` (the limbs one after the other): "
                         f"{serial:.2f} s = {serial / float(best['wall_s']):.2f}× the floor; "
                         f"the limbs on {default_jobs()} processes: {serial / analysis:.2f}× "
                         "faster.")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
