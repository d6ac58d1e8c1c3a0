"""Excitation design (issue 17): optimized trajectories against the recorder's Table II and
multisine on paper16, and against the recorder's random Fourier trajectory on a Unitree robot.

For each robot: ``legid-excite`` designs every limb once (seed 1, default budget; the
optimization time is measured), ``legid-record --excitation FILE`` plays it in the realistic
20 s hang with S sensor-noise seeds, and ``legid-analyze`` (``direct``, savgol, the realistic
IMU's residual biases) identifies one limb. Per excitation: the condition number (predicted from
the exact motion, and the analysis' own), the predicted standard error (Cramér–Rao bound of the
torque noise) against the observed RMS error over seeds and the reported (jackknife) standard
error, the median and p90 relative error |error| / max(|true|, 1e-3), the share within the
tolerance max(1 %·|true|, 1e-3), and the held-out torque error relative to each joint's RMS.

``--seeds S`` (default 20; ``--quick`` 3).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from legid import AnalysisOptions, analyze
from legid.analysis import LimbAnalysis
from legid.excitation.plan import (
    ExcitationSettings,
    Trajectory,
    design_excitation,
    predict_motion,
)
from legid.excitation.prediction import Prediction
from legid.excitation.trajectory_file import csv_text
from legid.model import RobotModel
from recorder.scenarios import PAPER16_URDF, ScenarioConfig, record, simulate
from recorder.sensors import PROFILES

FloatArray = NDArray[np.float64]
ROOT = Path(__file__).resolve().parents[1]
UNITREE = ROOT / ".." / "shared" / "external" / "unitree-urdfs" / "go1.urdf"
DURATION_S = 20.0
REL_TOL, ABS_TOL = 0.01, 1e-3
IMU_BIAS = (PROFILES["realistic"].gyro_bias, PROFILES["realistic"].accel_bias)


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


@dataclass(frozen=True)
class Row:
    label: str
    predicted: Prediction
    analyses: list[LimbAnalysis]
    optimization_s: float | None = None


def _design(model: RobotModel, folder: Path, name: str, criterion: str, accel_bias: str
            ) -> tuple[Path, float, dict[str, Prediction]]:
    settings = ExcitationSettings(duration_s=DURATION_S, criterion=criterion,  # type: ignore[arg-type]
                                  accel_bias=accel_bias)  # type: ignore[arg-type]
    start = time.perf_counter()
    excitation = design_excitation(model, settings)
    total = time.perf_counter() - start
    seconds = sum(limb.design.seconds for limb in excitation.limbs.values())  # SLSQP alone
    path = folder / f"{name}.csv"
    path.write_text(csv_text(excitation.trajectory), encoding="utf-8")
    predictions = {limb: e.prediction for limb, e in excitation.limbs.items()}
    log(f"  designed {name} ({criterion}, bias {accel_bias}): optimization {seconds:.0f} s, "
        f"with the predictions {total:.0f} s")
    return path, seconds, predictions


#: ``--accel-bias``: the analysis's choices each log is analyzed with (rows side by side).
ACCEL_BIAS: tuple[str, ...] = ("auto",)


def _runs(folder: Path, name: str, seeds: list[int], limb: str, urdf: Path | None,
          **config: object) -> tuple[dict[str, list[LimbAnalysis]], Trajectory]:
    out: dict[str, list[LimbAnalysis]] = {mode: [] for mode in ACCEL_BIAS}
    for seed in seeds:
        path = folder / f"{name}_{seed}.mcap"
        start = time.perf_counter()
        record(ScenarioConfig(scenario="hang", profile="realistic", seed=seed,
                              duration_s=DURATION_S, urdf=urdf, **config),  # type: ignore[arg-type]
               path)
        for mode in ACCEL_BIAS:
            analysis = analyze(path, AnalysisOptions(
                limbs=(limb,), methods=("direct",), imu_bias_std=IMU_BIAS,
                accel_bias=mode))  # type: ignore[arg-type]
            out[mode].append(analysis.limbs[limb])
        path.unlink()
        log(f"  {name} seed {seed}: recorded and analyzed in {time.perf_counter() - start:.0f} s")
    # The exact motion (simulator truth) of the ideal profile, for the predictions.
    result = simulate(ScenarioConfig(scenario="hang", profile="ideal", seed=seeds[0],
                                     duration_s=DURATION_S, urdf=urdf,
                                     **config))  # type: ignore[arg-type]
    t = result.joints.t_ns * 1e-9
    exact = Trajectory(t, tuple(result.joints.names), result.q, result.dq, result.ddq)
    return out, exact


def _metrics(row: Row) -> dict[str, float]:
    true = row.analyses[0].true_values
    assert true is not None
    est = np.array([a.methods["direct"].result.estimates for a in row.analyses])
    se = np.array([a.methods["direct"].result.std_errors for a in row.analyses])
    err = est - true
    rel = np.abs(err) / np.maximum(np.abs(true), ABS_TOL)
    within = np.abs(err) <= np.maximum(REL_TOL * np.abs(true), ABS_TOL)
    held = np.array([a.methods["direct"].holdout_rms / a.torque_rms for a in row.analyses])
    cond = np.median([a.methods["direct"].result.condition_numbers[0] for a in row.analyses])
    bias = [a.accel_bias.get("inverse_dynamics") for a in row.analyses]
    estimated = [b.estimated for b in bias if b is not None]
    rmse = np.sqrt(np.mean(err**2, axis=0))
    ratio = np.median(rmse / row.predicted.standard_errors)  # same base parameters
    sensors = row.predicted.sensor_errors
    assert sensors is not None
    return {
        "cond_pred": row.predicted.condition_number, "cond": float(cond),
        "se_pred": float(np.median(row.predicted.standard_errors)),
        "se_sensors": float(np.median(sensors)),
        "rmse_over_sensors": float(np.median(rmse / sensors)),
        "kept": row.predicted.kept_share,
        "rmse": float(np.median(rmse)), "se_reported": float(np.median(se)),
        "rmse_over_pred": float(ratio),
        "median": float(np.median(rel)), "p90": float(np.percentile(rel, 90)),
        "within": float(np.mean(within)),
        "held_median": float(np.median(np.median(held, axis=0))),
        "held_worst": float(np.max(held)),
        "bias_dirs": float(np.median(estimated)) if estimated else 0.0,
    }


def _table(robot: str, rows: list[Row], seeds: int) -> str:
    lines = [
        f"### {robot}: realistic 20 s hang, {seeds} seeds, `direct`",
        "",
        "| excitation | kept (predicted) | condition (predicted / analysis) | σ CRB | σ sensors "
        "| RMS error | σ reported | RMS / CRB | RMS / σ sensors | rel. error median | p90 "
        "| within tolerance | held-out median / worst | b estimated (axes) | optimization |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        m = _metrics(row)
        opt = f"{row.optimization_s:.0f} s" if row.optimization_s is not None else "–"
        lines.append(
            f"| {row.label} | {m['kept']:.0%} | {m['cond_pred']:.0f} / {m['cond']:.0f} | "
            f"{m['se_pred']:.2g} | {m['se_sensors']:.2g} | "
            f"{m['rmse']:.2g} | {m['se_reported']:.2g} | {m['rmse_over_pred']:.1f} | "
            f"{m['rmse_over_sensors']:.2f} | "
            f"{m['median']:.2%} | {m['p90']:.1%} | {m['within']:.1%} | "
            f"{m['held_median']:.2%} / {m['held_worst']:.2%} | {m['bias_dirs']:.0f} | {opt} |")
    return "\n".join(lines) + "\n"


def _label(label: str, mode: str) -> str:
    return label if len(ACCEL_BIAS) == 1 else f"{label}, accel bias {mode}"


def robot_rows(folder: Path, name: str, urdf: Path | None, limb: str, seeds: list[int],
               references: dict[str, dict[str, object]], criteria: tuple[str, ...]
               ) -> list[Row]:
    model = RobotModel.from_urdf_file(urdf or PAPER16_URDF)
    settings = ExcitationSettings(duration_s=DURATION_S)
    rows: list[Row] = []
    for label, config in references.items():
        log(f"{name}: {label}")
        runs, exact = _runs(folder, f"{name}_{label}", seeds, limb, urdf, **config)
        for mode, analyses in runs.items():
            pred = predict_motion(model, exact, [limb], settings,
                                  bases={limb: analyses[0].base})[limb]
            rows.append(Row(_label(label, mode), pred, analyses, None))
    for spec in criteria:
        criterion, _, accel_bias = spec.partition(":")
        accel_bias = accel_bias or "auto"
        tag = f"{criterion}_{accel_bias}"
        path, seconds, _preds = _design(model, folder, f"{name}_{tag}", criterion, accel_bias)
        log(f"{name}: optimized ({spec})")
        runs, exact = _runs(folder, f"{name}_{tag}", seeds, limb, urdf,
                            excitation="file", excitation_file=path)
        what = "b estimated" if accel_bias != "off" else "σ_β propagated"
        for mode, analyses in runs.items():
            pred = predict_motion(model, exact, [limb], settings,
                                  bases={limb: analyses[0].base})[limb]
            rows.append(Row(_label(f"optimized ({criterion}, {what})", mode), pred, analyses,
                            seconds))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_excitation")
    parser.add_argument("--quick", action="store_true", help="3 seeds")
    parser.add_argument("--seeds", type=int, default=None, help="noise seeds (default 20)")
    parser.add_argument("--unitree-seeds", type=int, default=None,
                        help="seeds of the Unitree robot (default: --seeds; 0: skip it)")
    parser.add_argument("--criteria", default="d-optimal,condition",
                        help="designs of paper16 (comma-separated criteria, each with the "
                        "design's `accel_bias` after a colon, e.g. d-optimal:off, main's "
                        "σ_β-propagating criterion; default auto: both criteria)")
    parser.add_argument("--no-references", action="store_true",
                        help="the designs only (not Table II, multisine, recorder fourier)")
    parser.add_argument("--robot", choices=("both", "paper16", "go1"), default="both",
                        help="which robot (run the two in separate processes side by side)")
    parser.add_argument("--accel-bias", default="auto",
                        help="the analysis's accel_bias choices, side by side (e.g. off,auto)")
    args = parser.parse_args(argv)
    global ACCEL_BIAS
    ACCEL_BIAS = tuple(args.accel_bias.split(","))
    seeds = list(range(1, 1 + (args.seeds or (3 if args.quick else 20))))
    n_unitree = len(seeds) if args.unitree_seeds is None else args.unitree_seeds
    useeds = list(range(1, 1 + n_unitree))
    criteria = tuple(c for c in args.criteria.split(",") if c)
    start = time.perf_counter()
    sections = []
    with tempfile.TemporaryDirectory(prefix="legid-bench-excitation-") as tmp:
        folder = Path(tmp)
        if args.robot in ("both", "paper16"):
            rows = robot_rows(folder, "paper16", None, "LF", seeds,
                              {} if args.no_references else
                              {"Table II": {"excitation": "table2"},
                               "multisine": {"excitation": "multisine"}},
                              criteria)
            sections.append(_table("paper16 LF", rows, len(seeds)))
            log(sections[-1])
        if UNITREE.is_file() and useeds and args.robot in ("both", "go1"):
            rows = robot_rows(folder, "go1", UNITREE.resolve(), "FL", useeds,
                              {} if args.no_references else
                              {"recorder fourier": {"excitation": "fourier"}},
                              tuple(c for c in criteria if c.startswith("d-optimal"))
                              or ("d-optimal",))
            sections.append(_table("Unitree go1 FL", rows, len(useeds)))
            log(sections[-1])
    wall = time.perf_counter() - start
    print("# Excitation design (issue 17)\n\n"
          f"`python -m benchmarks.bench_excitation {' '.join(argv or sys.argv[1:])}`: "
          f"{wall:.0f} s. "
          "Kept: share of the identification samples the analysis is predicted to keep "
          "(every joint moving). Condition: unscaled base regressor (predicted: exact motion's "
          "kept rows; analysis: `direct`'s, median over seeds). σ CRB: Cramér–Rao bound of the "
          "torque noise; σ sensors: `legid.excitation.noise` (every sensor of the realistic "
          "profile, errors in variables through the filter); both median over base "
          "parameters. RMS error: per parameter over seeds, median over "
          "parameters; RMS / σ: median over parameters of their ratio. Relative error "
          "|error| / max(|true|, 1e-3), median and p90 over seeds × parameters; tolerance "
          "max(1 %·|true|, 1e-3). Held-out: RMS of the torque error on the last 25 % / the "
          "joint's torque RMS (median over joints and seeds / worst). Optimization: "
          "`legid-excite` for every limb, default budget (75 s), on this machine.\n\n"
          + "\n".join(sections))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
