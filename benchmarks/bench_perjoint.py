"""Per-joint row selection (``legid.sample_selection``): coverage and held-out error per limb.

For each log (recorded here when a robot is named: a realistic hang, or a given excitation),
``analyze`` with the defaults and, per limb and method: the share of the identification samples
kept per joint, the condition number, the 3σ coverage of the truth (|error| ≤ 3 reported
standard errors), the median and p90 relative error |error| / max(|true|, 1e-3), and the
held-out torque error per joint (moving samples / every sample, % of the joint's torque RMS),
beside the same error of the log's true parameters (the floor the filtered torque sensor's
noise sets: no identification does better).
``--cross`` repeats the analysis with other values of
``legid.sample_selection.CROSS_MARGIN_FRACTION`` (the margin row s leaves around the other
joints' velocity reversals), ``--accfree all`` with the acceleration-free rows on the samples
where every joint moves (``legid.limb_identification.ACCELERATION_FREE_PER_JOINT`` off), side
by side in one run.

    python -m benchmarks.bench_perjoint --robot go2w --robot go1 --seed 1 --cross 0 0.25 0.5
    python -m benchmarks.bench_perjoint --log rec.mcap --limb LF --methods direct
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pybullet_data

import legid.limb_identification as identification
import legid.sample_selection as selection
from legid import AnalysisOptions, analyze
from legid.analysis import TRUTH
from legid.log_survey import survey_log
from legid.sample_selection import usable_samples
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


def _truth_floor(path: Path, options: AnalysisOptions, analysis: Any, name: str
                 ) -> tuple[Any, Any] | None:
    """(n,) held-out RMS error of the true parameters / torque RMS on each joint's moving
    samples (the selection the analysis used), and (n,) direct's recomputed on the same rows
    (a check that the rows are the analysis's), or None without truth."""
    limb = analysis.limbs[name]
    if limb.predictions is None or TRUTH not in limb.predictions:
        return None
    entry = survey_log(str(path), options).levels.get(name)
    levels: Any = entry[0] if entry is not None else "margin"
    signals = analysis.whole("bench").signals
    mask = usable_samples(signals, limb.dynamics.columns, limb=name, options=analysis.options,
                          rate_hz=analysis.setup.rate_hz, level=levels)
    if mask.ndim == 1:  # before the per-joint selection: one mask for every joint
        mask = np.repeat(mask[:, None], len(limb.dynamics.columns), axis=1)
    mask[: analysis.n_identification] = False
    tau = signals.tau[:, list(limb.dynamics.columns)]
    rms = np.sqrt(np.sum(np.where(mask, tau, 0.0) ** 2, axis=0) / mask.sum(axis=0))

    def relative(pred: Any) -> Any:
        e = np.where(mask, tau - pred, 0.0)
        return np.sqrt(np.sum(e**2, axis=0) / mask.sum(axis=0)) / rms

    first = next(iter(limb.methods))
    return relative(limb.predictions[TRUTH]), relative(limb.predictions[first])


def limb_rows(path: Path, options: AnalysisOptions) -> list[dict[str, Any]]:
    """One row per limb and method of the analysis of ``path``."""
    analysis = analyze(path, dataclasses.replace(options, keep_predictions=True))
    out = []
    for name, limb in analysis.limbs.items():
        floor = _truth_floor(path, options, analysis, name)
        if floor is not None:
            first = limb.methods[next(iter(limb.methods))]
            if first.holdout_rms is not None and limb.torque_rms is not None:
                np.testing.assert_allclose(floor[1], first.holdout_rms / limb.torque_rms,
                                           rtol=1e-6)
        shares = getattr(limb, "joint_moving_fraction", None)
        if shares is None:
            shares = np.full(len(limb.limb.joints), limb.moving_fraction)
        share = np.asarray(shares)  # of the log's samples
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
            if floor is not None:
                row["floor"] = floor[0].tolist()
            if outcome.holdout_rms_all is not None and limb.torque_rms_all is not None:
                row["holdout_all"] = (outcome.holdout_rms_all / limb.torque_rms_all).tolist()
            out.append(row)
    return out


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f}%"


def _worst(row: dict[str, Any]) -> str:
    if "holdout" not in row:
        return "–"
    j = int(np.argmax(row["holdout"]))
    floor = f" ({_pct(row['floor'][j])})" if "floor" in row else ""
    return f"{_pct(row['holdout'][j])}{floor}"


def markdown(label: str, cross: float, rows: list[dict[str, Any]]) -> list[str]:
    lines = [f"\n{label}, CROSS_MARGIN_FRACTION = {cross:g}\n",
             "| limb | method | kept per joint (share of the log) | condition | coverage | "
             "median | p90 | "
             "held-out moving, worst joint (truth's there) | every sample, worst |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        kept = ", ".join(f"{100 * k:.0f}" for k in r["kept"])
        lines.append(
            f"| {r['limb']} | {r['method']} | {kept} % | {r['condition']:.3g} | "
            f"{_pct(r.get('coverage'))} | {_pct(r.get('median'))} | {_pct(r.get('p90'))} | "
            f"{_worst(r)} | "
            f"{_pct(max(r['holdout_all'])) if 'holdout_all' in r else '–'} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", action="append", default=[], choices=sorted(ROBOTS))
    parser.add_argument("--log", action="append", default=[], type=Path)
    parser.add_argument("--seed", type=int, action="append", default=[])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--cross", type=float, nargs="+",
                        default=[getattr(selection, "CROSS_MARGIN_FRACTION", 0.0)])
    parser.add_argument("--accfree", nargs="+", default=["per-joint"],
                        choices=["per-joint", "all"])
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
                                      urdf=urdf), path)
                logs.append((f"{robot}, realistic {args.duration:g} s hang, seed {seed}", path))
        for label, path in logs:
            for cross, accfree in itertools.product(args.cross, args.accfree):
                selection.CROSS_MARGIN_FRACTION = cross  # type: ignore[misc]
                identification.ACCELERATION_FREE_PER_JOINT = accfree == "per-joint"
                print("\n".join(markdown(f"{label}, acceleration-free rows {accfree}", cross,
                                          limb_rows(path, options))), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
