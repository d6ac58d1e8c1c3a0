"""Per-joint row selection (``legid.sample_selection``): coverage and held-out error per limb.

For each log (recorded here when a robot is named: a realistic hang, or a given excitation),
``analyze`` with the defaults and, per limb and method: the share of the identification samples
kept per joint, the condition number, the 3σ coverage of the truth (|error| ≤ 3 reported
standard errors), the median and p90 relative error |error| / max(|true|, 1e-3), and the
held-out torque error per joint (moving samples / every sample, % of the joint's torque RMS).
``--cross`` repeats the analysis with other values of
``legid.sample_selection.CROSS_MARGIN_FRACTION`` (the margin row s leaves around the other
joints' velocity reversals), side by side in one run.

    python -m benchmarks.bench_perjoint --robot go2w --robot go1 --seed 1 --cross 0 0.25 0.5
    python -m benchmarks.bench_perjoint --log rec.mcap --limb LF --methods direct
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pybullet_data

import legid.sample_selection as selection
from legid import AnalysisOptions, analyze
from recorder.scenarios import ScenarioConfig, record

_UNITREE = Path(__file__).resolve().parents[1] / ".." / "shared" / "external" / "unitree-urdfs"
_PB = Path(pybullet_data.getDataPath())
ROBOTS: dict[str, Path | None] = {
    "paper16": None,
    "go2w": _UNITREE / "go2w_description.urdf",
    "go1": _UNITREE / "go1.urdf",
    "aliengo": _UNITREE / "aliengo.urdf",
    "a1": _PB / "a1/a1.urdf",
    "laikago": _PB / "laikago/laikago_toes_zup.urdf",
}


def limb_rows(path: Path, options: AnalysisOptions) -> list[dict[str, Any]]:
    """One row per limb and method of the analysis of ``path``."""
    analysis = analyze(path, options)
    out = []
    for name, limb in analysis.limbs.items():
        shares = getattr(limb, "joint_moving_fraction", None)
        if shares is None:
            shares = np.full(len(limb.limb.joints), limb.moving_fraction)
        share = np.asarray(shares) * analysis.n_samples / max(1, analysis.n_identification)
        for method, outcome in limb.methods.items():
            result = outcome.result
            row: dict[str, Any] = {"limb": name, "method": method,
                                   "kept": [min(1.0, float(s)) for s in share],
                                   "condition": float(result.condition_numbers[0])}
            if limb.true_values is not None:
                error = result.estimates - limb.true_values
                ok = np.isfinite(error)
                row["coverage"] = float(np.mean(np.abs(error[ok]) <= 3 * result.std_errors[ok]))
                rel = np.abs(error[ok]) / np.maximum(np.abs(limb.true_values[ok]), 1e-3)
                row["median"], row["p90"] = (float(np.median(rel)),
                                             float(np.percentile(rel, 90)))
            if outcome.holdout_rms is not None and limb.torque_rms is not None:
                row["holdout"] = (outcome.holdout_rms / limb.torque_rms).tolist()
            if outcome.holdout_rms_all is not None and limb.torque_rms_all is not None:
                row["holdout_all"] = (outcome.holdout_rms_all / limb.torque_rms_all).tolist()
            out.append(row)
    return out


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f}%"


def markdown(label: str, cross: float, rows: list[dict[str, Any]]) -> list[str]:
    lines = [f"\n{label}, CROSS_MARGIN_FRACTION = {cross:g}\n",
             "| limb | method | kept per joint | condition | coverage | median | p90 | "
             "held-out moving, worst joint | every sample, worst |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        kept = ", ".join(f"{100 * k:.0f}" for k in r["kept"])
        lines.append(
            f"| {r['limb']} | {r['method']} | {kept} % | {r['condition']:.3g} | "
            f"{_pct(r.get('coverage'))} | {_pct(r.get('median'))} | {_pct(r.get('p90'))} | "
            f"{_pct(max(r['holdout'])) if 'holdout' in r else '–'} | "
            f"{_pct(max(r['holdout_all'])) if 'holdout_all' in r else '–'} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", action="append", default=[], choices=sorted(ROBOTS))
    parser.add_argument("--log", action="append", default=[], type=Path)
    parser.add_argument("--seed", type=int, action="append", default=[])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--cross", type=float, nargs="+", default=[getattr(selection, "CROSS_MARGIN_FRACTION", 0.0)])
    parser.add_argument("--limb", action="append", default=None)
    parser.add_argument("--methods", default="direct,eb")
    args = parser.parse_args(argv)
    options = AnalysisOptions(methods=tuple(args.methods.split(",")),  # type: ignore[arg-type]
                              limbs=tuple(args.limb) if args.limb else None)
    with tempfile.TemporaryDirectory() as tmp:
        logs: list[tuple[str, Path]] = [(str(p), p) for p in args.log]
        for robot in args.robot:
            for seed in args.seed or [1]:
                path = Path(tmp) / f"{robot}_{seed}.mcap"
                urdf = ROBOTS[robot]
                record(ScenarioConfig(scenario="hang", profile="realistic",
                                      duration_s=args.duration, seed=seed,
                                      urdf=None if urdf is None else str(urdf)), path)
                logs.append((f"{robot}, realistic {args.duration:g} s hang, seed {seed}", path))
        for label, path in logs:
            for cross in args.cross:
                selection.CROSS_MARGIN_FRACTION = cross  # type: ignore[misc]
                print("\n".join(markdown(label, cross, limb_rows(path, options))), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
