"""Several logs (issue 18): pooled against single logs, serial against processes and Dask, and a
simulated fleet through ``legid-fleet``'s analysis.

1. Two 20 s ``realistic`` paper16 hang logs (seeds 1, 2), limb LF, every method, with the
   realistic profile's residual IMU biases given (``imu_bias_std``): each alone and pooled;
   per method the median standard error and the median |error| against the simulator's truth
   over every base parameter of every limb. Targets: pooled median σ ≤ 0.8 × either alone;
   pooled median |error| no worse than either alone.
2. The same pooled analysis serially, with 2 worker processes and on a 2-worker Dask
   ``LocalCluster`` (the cluster's start included): wall time and the largest relative
   difference of any estimate or standard error from the serial run (target ≤ 1e-9).
3. A simulated fleet: two robots, three 10 s realistic hang logs each (seeds 101–103,
   201–203); the second robot's viscous friction is 1.5 N·m·s/rad on its third day
   (``legid-record --fv 1.5``) instead of 1. Every limb, ``direct``, 4σ, the IMU biases given
   (``--no-bias`` adds the run without them). Target: every joint's ``fv`` of the worn robot
   flagged, nothing on the healthy one.

``--quick``: 6 s and 4 s logs. ``--folder DIR`` keeps (and reuses) the recordings.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import legid
from legid.fleet import analyze_fleet
from legid.options import AnalysisOptions
from legid.parallel import DaskRunner, ProcessRunner, Runner, SerialRunner
from legid.pooled import PooledAnalysis, analyze_logs
from recorder.scenarios import ScenarioConfig, record

IMU_BIAS = (0.00087, 0.0098)  # the realistic profile's residual biases (docs/sensors.md)


def _record(folder: Path, name: str, config: ScenarioConfig) -> Path:
    path = folder / name
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        record(config, path)
    return path


def _medians(limbs: dict[str, legid.LimbAnalysis] | object) -> dict[str, tuple[float, float]]:
    out: dict[str, tuple[float, float]] = {}
    sigmas: dict[str, list[float]] = {}
    errors: dict[str, list[float]] = {}
    for limb in limbs.values():  # type: ignore[attr-defined]
        for method, outcome in limb.methods.items():
            sigmas.setdefault(method, []).extend(outcome.result.std_errors)
            errors.setdefault(method, []).extend(np.abs(outcome.result.estimates
                                                        - limb.true_values))
    for method in sigmas:
        out[method] = (float(np.median(sigmas[method])), float(np.median(errors[method])))
    return out


def _difference(a: PooledAnalysis, b: PooledAnalysis) -> float:
    worst = 0.0
    for name, limb in a.analysis.limbs.items():
        for method, outcome in limb.methods.items():
            other = b.analysis.limbs[name].methods[method].result
            for x, y in ((outcome.result.estimates, other.estimates),
                         (outcome.result.std_errors, other.std_errors)):
                rel = np.abs(x - y) / np.maximum(np.abs(x), 1e-300)
                worst = max(worst, float(np.max(rel)))
    return worst


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_pooled")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--folder", type=Path, default=None)
    parser.add_argument("--parts", default="pooled,runners,fleet",
                        help="comma-separated subset of pooled,runners,fleet")
    parser.add_argument("--no-bias", action="store_true",
                        help="also run the fleet without the IMU biases")
    args = parser.parse_args(argv)
    long_s, day_s = (6.0, 4.0) if args.quick else (20.0, 10.0)
    with tempfile.TemporaryDirectory() as temp:
        folder = args.folder or Path(temp)
        logs = [_record(folder, f"hang{long_s:g}_{seed}.mcap", ScenarioConfig(
            scenario="hang", profile="realistic", duration_s=long_s, seed=seed))
            for seed in (1, 2)]
        options = AnalysisOptions(limbs=("LF",), imu_bias_std=IMU_BIAS)
        print(f"## Several logs (`benchmarks/bench_pooled.py`{' --quick' if args.quick else ''})"
              "\n")
        print(f"### Pooled against single logs: two {long_s:g} s realistic hang logs, limb LF, "
              "`--imu-bias-std 0.00087,0.0098`\n")
        parts = set(args.parts.split(","))
        single = ([_medians(legid.analyze(log, options).limbs) for log in logs]
                  if "pooled" in parts else [])
        times: dict[str, float] = {}
        runs: dict[str, PooledAnalysis] = {}
        labels = ("serial", "--jobs 2", "--scheduler local (2 workers)")
        for label in labels if "runners" in parts else labels[:1] if single else ():
            start = time.perf_counter()
            work: Runner
            if label == "serial":
                work = SerialRunner()
            elif label == "--jobs 2":
                work = ProcessRunner(2)
            else:
                work = DaskRunner("local", 2)
            try:
                runs[label] = analyze_logs(logs, options, runner=work)
            finally:
                work.close()
            times[label] = time.perf_counter() - start
        pooled = _medians(runs["serial"].analysis.limbs) if single else {}
        print("| method | median σ: log 1 | log 2 | pooled | pooled / best single | "
              "median \\|error\\|: log 1 | log 2 | pooled |")
        print("|---|---|---|---|---|---|---|---|")
        for method, (sigma, error) in pooled.items():
            s1, e1 = single[0][method]
            s2, e2 = single[1][method]
            print(f"| {method} | {s1:.4g} | {s2:.4g} | {sigma:.4g} | "
                  f"{sigma / min(s1, s2):.2f} | {e1:.4g} | {e2:.4g} | {error:.4g} |")
        if "runners" in parts:
            print("\n### Serial, processes, Dask (the same pooled analysis)\n")
            print("| runner | wall time [s] | largest relative difference from serial |")
            print("|---|---|---|")
        for label in times if "runners" in parts else ():
            diff = 0.0 if label == "serial" else _difference(runs["serial"], runs[label])
            print(f"| {label} | {times[label]:.1f} | {diff:.1e} |")
        if "fleet" not in parts:
            return 0
        fleet = folder / "fleet"
        for robot, base, worn in (("healthy", 100, False), ("worn", 200, True)):
            for day in (1, 2, 3):
                fv = 1.5 if worn and day == 3 else 1.0
                _record(fleet / robot, f"day{day}.mcap", ScenarioConfig(
                    scenario="hang", profile="realistic", duration_s=day_s, seed=base + day,
                    fv=fv))
        print(f"\n### Simulated fleet: two robots, three {day_s:g} s days each, the worn "
              "robot's fv 1 → 1.5 on day 3 (`direct`, 4σ)\n")
        print("| IMU biases given | robot | changes flagged | fv flagged on day 3 | "
              "other parameters flagged |")
        print("|---|---|---|---|---|")
        for bias in (IMU_BIAS, None) if args.no_bias else (IMU_BIAS,):
            opts = AnalysisOptions(methods=("direct",), imu_bias_std=bias)
            work = ProcessRunner(2)
            try:
                result = analyze_fleet(fleet, opts, runner=work)
            finally:
                work.close()
            for robot in ("healthy", "worn"):
                flagged = [c for c in result.changes if c.robot == robot]
                fv = sorted({c.parameter for c in flagged if c.parameter.endswith(".fv")
                             and c.log == "day3.mcap"})
                other = [f"{c.log} {c.parameter} {c.change_sigma:+.1f}σ" for c in flagged
                         if not c.parameter.endswith(".fv")]
                print(f"| {'yes' if bias else 'no'} | {robot} | {len(flagged)} | "
                      f"{len(fv)} of 16 | {'; '.join(other[:4]) or '—'}"
                      f"{' …' if len(other) > 4 else ''} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
