"""The accelerometer's bias estimated with each limb's parameters against its σ propagated.

For each realistic log: ``legid-analyze --methods direct,eb`` with ``--accel-bias off`` (the σ
shifts, the former default) and the default ``auto``. Per method, over every limb's base
parameters: 3σ coverage, std of z = error / σ, median relative error
|estimate − truth| / max(|truth|, 1e-3), share within max(1 %·|truth|, 1e-3), median σ, worst
held-out error (moving samples, % of the joint's torque RMS); and per log the limbs whose bias
``auto`` estimated, with b̂'s error against the bias the recorder drew (the log's
``legid.truth`` ``imu_accel_bias``, or redrawn from its seed and profile for logs recorded
before it was written) in b̂'s standard errors.

    python -m benchmarks.bench_accel_bias LOG.mcap [LOG.mcap ...]
    python -m benchmarks.bench_accel_bias --record paper16,go1 --seeds 1,2 --duration 20
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from benchmarks.bench_robots import ROBOTS
from benchmarks.bench_still_body import METHODS, analyze_json, method_figures
from legid.schema import TRUTH_ACCEL_BIAS, TRUTH_METADATA_NAME
from recorder import sensors
from recorder.scenarios import ScenarioConfig, record


def drawn_bias(log: Path) -> np.ndarray | None:
    """The accelerometer bias the recorder drew for ``log`` [m/s²]."""
    meta: dict[str, dict[str, str]] = {}
    with open(log, "rb") as f:
        for r in make_reader(f).iter_metadata():
            meta[r.name] = dict(r.metadata)
    truth = meta.get(TRUTH_METADATA_NAME, {})
    if TRUTH_ACCEL_BIAS in truth:
        return np.array(json.loads(truth[TRUTH_ACCEL_BIAS]))
    legid = meta.get("legid", {})
    if "seed" not in legid or "sensor_profile" not in legid:
        return None
    prof = sensors.profile(legid["sensor_profile"])
    stream = sensors.SensorStream(prof, int(legid["seed"]), 1e-3, 1000.0)
    return stream.accel_bias


def _cells(f: dict[str, np.ndarray], ok: np.ndarray) -> str:
    t, e, s = f["truth"][ok], f["est"][ok], f["se"][ok]
    z = (e - t) / s
    rel = np.abs(e - t) / np.maximum(np.abs(t), 1e-3)
    within = np.abs(e - t) <= np.maximum(0.01 * np.abs(t), 1e-3)
    return (f"{100 * np.mean(np.abs(z) <= 3):.1f} % | {np.std(z):.2f} | "
            f"{100 * np.median(rel):.2f} % | {100 * np.mean(within):.1f} % | "
            f"{np.median(s):.2g} | {100 * np.max(f['holdout']):.2f} %")


def compare(log: Path, folder: Path) -> tuple[list[str], list[str]]:
    """Markdown rows per method, and one row per limb about b̂."""
    off = analyze_json(log, folder / f"{log.stem}.off.json", ["--accel-bias", "off"])
    auto = analyze_json(log, folder / f"{log.stem}.auto.json", [])
    rows = []
    for method in METHODS:
        a, b = method_figures(off, method), method_figures(auto, method)
        ok = np.isfinite(a["truth"]) & np.isfinite(a["se"]) & np.isfinite(b["se"])
        rows.append(f"| {log.stem} | {method} | {_cells(a, ok)} | {_cells(b, ok)} |")
    truth = drawn_bias(log)
    bias_rows = []
    limbs = auto["limbs"]
    assert isinstance(limbs, dict)
    for name, limb in limbs.items():
        entry = limb["accelerometer_bias"].get("inverse_dynamics")
        if entry is None:
            continue
        value, std = np.array(entry["value_m_s2"]), np.array(entry["std_m_s2"])
        z = "–"
        if truth is not None and entry["estimated_directions"] == 3:
            z = ", ".join(f"{v:+.1f}" for v in (value - truth) / std)
        bias_rows.append(
            f"| {log.stem} | {name} | {entry['estimated_directions']} | "
            + ", ".join(f"{v:.4f}" for v in entry["free_std_m_s2"])
            + f" | {', '.join(f'{v:+.4f}' for v in value)} | "
            + ", ".join(f"{v:.4f}" for v in std) + f" | {z} |")
    return rows, bias_rows


def main(argv: list[str] | None = None) -> int:
    """Print the Markdown tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="*", type=Path)
    parser.add_argument("--record", default="", help="robots to record (paper16, go1, ...)")
    parser.add_argument("--seeds", default="1,2")
    parser.add_argument("--duration", type=float, default=20.0)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        logs = list(args.logs)
        for robot in filter(None, args.record.split(",")):
            for seed in (int(s) for s in args.seeds.split(",")):
                log = folder / f"{robot}_{seed}_{args.duration:g}.mcap"
                record(ScenarioConfig(scenario="hang", profile="realistic", seed=seed,
                                      duration_s=args.duration,
                                      urdf=None if robot == "paper16" else ROBOTS[robot]), log)
                logs.append(log)
        head = ("coverage | std z | median error | within | median σ | worst held-out")
        print("| log | method | " + " | ".join(f"{c} off" for c in head.split(" | "))
              + " | " + " | ".join(f"{c} auto" for c in head.split(" | ")) + " |")
        print("|---|---|" + "---|" * 12)
        bias_table = []
        for log in logs:
            rows, bias_rows = compare(log, folder)
            for row in rows:
                print(row, flush=True)
            bias_table += bias_rows
        print("\n| log | limb | directions estimated | σ of the free directions [m/s²] | "
              "b̂ [m/s²] | σ(b̂) | (b̂ − drawn) / σ |")
        print("|---|---|---|---|---|---|---|")
        for row in bias_table:
            print(row)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
