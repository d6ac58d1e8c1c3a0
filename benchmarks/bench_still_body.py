"""The still body's gravity against the per-sample IMU, on welded realistic hangs (issue 14).

For each robot and seed: a realistic hang (``legid-record --profile realistic --duration D``),
analyzed twice with ``--methods direct,eb``: ``--still-body off`` (the IMU per sample, the
former default) and the default (``auto``, which takes a welded body as still). Per method,
over every limb's base parameters: 3σ coverage against the log's truth, the median relative
error |estimate − truth| / max(|truth|, 1e-3), the worst joint's held-out error on the moving
samples (% of its torque RMS), and how far the estimates moved (median |Δ| / σ).

    python -m benchmarks.bench_still_body [--robots paper16,go1] [--seeds 1,2] [--duration 20]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.bench_robots import ROBOTS, SIGMAS
from legid.cli import run
from recorder.scenarios import ScenarioConfig, record

METHODS = ("direct", "eb")


def analyze_json(log: Path, out: Path, extra: list[str]) -> dict[str, object]:
    """``legid-analyze LOG --json OUT`` (quiet, ``METHODS``, ``extra`` options) and its JSON."""
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = run([str(log), "--json", str(out), "--no-rrd", "--quiet", "--force",
                    "--methods", ",".join(METHODS), *extra])
    if code != 0:
        raise RuntimeError(f"legid-analyze {log.name} {' '.join(extra)}: exit {code}")
    document: dict[str, object] = json.loads(out.read_text())
    return document


def method_figures(document: dict[str, object], method: str) -> dict[str, np.ndarray]:
    """Truth, estimates and standard errors over every limb of ``method``, and each limb's worst
    held-out relative error."""
    limbs = document["limbs"]
    assert isinstance(limbs, dict)
    truth, est, se, holdout = [], [], [], []
    for limb in limbs.values():
        entry = limb["methods"][method]
        truth += [np.nan if p["true"] is None else p["true"] for p in limb["base_parameters"]]
        est += [np.nan if v is None else v for v in entry["estimates"]]
        se += [np.nan if v is None else v for v in entry["std_errors"]]
        holdout.append(max(v for v in entry["holdout_relative"] if v is not None))
    return {"truth": np.array(truth, float), "est": np.array(est, float),
            "se": np.array(se, float), "holdout": np.array(holdout, float)}


def compare(robot: str, seed: int, duration_s: float, folder: Path) -> list[str]:
    """Markdown rows (one per method) for one robot and seed."""
    urdf = None if robot == "paper16" else ROBOTS[robot]
    log = folder / f"{robot.split()[0]}_{seed}.mcap"
    record(ScenarioConfig(scenario="hang", profile="realistic", seed=seed,
                          duration_s=duration_s, urdf=urdf), log)
    off = analyze_json(log, log.with_suffix(".off.json"), ["--still-body", "off"])
    auto = analyze_json(log, log.with_suffix(".auto.json"), [])
    options = auto["options"]
    assert isinstance(options, dict)
    rows = []
    for method in METHODS:
        a, b = method_figures(off, method), method_figures(auto, method)
        ok = np.isfinite(a["truth"]) & np.isfinite(a["se"]) & np.isfinite(b["se"])

        def cells(f: dict[str, np.ndarray], ok: np.ndarray = ok) -> str:
            t, e, s = f["truth"][ok], f["est"][ok], f["se"][ok]
            covered = np.mean(np.abs(e - t) <= SIGMAS * s)
            rel = np.median(np.abs(e - t) / np.maximum(np.abs(t), 1e-3))
            return (f"{100 * covered:.1f} % | {100 * rel:.2f} % | "
                    f"{100 * np.max(f['holdout']):.2f} %")

        moved = np.median(np.abs(a["est"][ok] - b["est"][ok]) / a["se"][ok])
        rows.append(f"| {robot} | {seed} | {method} | {cells(a)} | {cells(b)} | "
                    f"{'still' if options['still_body'] else 'IMU'} | {moved:.2f} |")
    return rows


def main(argv: list[str] | None = None) -> int:
    """Print the Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default="paper16,go1,go2w")
    parser.add_argument("--seeds", default="1,2")
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--quick", action="store_true", help="paper16, one seed, 8 s")
    args = parser.parse_args(argv)
    robots = ["paper16"] if args.quick else args.robots.split(",")
    seeds = [1] if args.quick else [int(s) for s in args.seeds.split(",")]
    duration = 8.0 if args.quick else args.duration
    print("### Still body against the per-sample IMU (`benchmarks/bench_still_body.py`)\n")
    print(f"Realistic {duration:g} s hangs, `--methods direct,eb`; per method over every limb's "
          "base parameters: 3σ coverage, median relative error, worst held-out error (moving "
          "samples); 'moved': median |Δestimate| / σ between the two runs.\n")
    print("| robot | seed | method | coverage off | median error off | worst held-out off | "
          "coverage auto | median error auto | worst held-out auto | auto chose | moved |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for robot in robots:
            for seed in seeds:
                for row in compare(robot, seed, duration, Path(tmp)):
                    print(row, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
