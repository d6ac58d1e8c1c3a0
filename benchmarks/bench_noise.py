"""Noise study (issue 8): how sensor noise reaches the base parameters of each method.

One 20 s ``hang`` recording of paper16 (Table II torques, 1 kHz) is simulated once with the
``ideal`` profile; every noisy log is that exact motion measured through a scaled copy of the
``realistic`` :class:`~recorder.sensors.SensorProfile` (``recorder.sensors.measure_joints`` /
``measure_imu``, seeded), written with ``write_mcap`` to a temporary folder and analyzed with
``legid.pipeline.analyze`` (limb LF, all four methods, both filters). Three sweeps, one sensor at
a time, the others at ``realistic``:

- *encoder*: resolution 17 / 19 / 21 / 23 bit (the velocity stays the backward difference of the
  quantised position, so the velocity noise scales with the step too);
- *torque*: joint-torque sensor σ × 0.3 / 1 / 3 (0.015 / 0.05 / 0.15 N·m);
- *IMU*: gyro and accelerometer noise densities and residual biases, all × 0.3 / 1 / 3.

Per cell (level × filter × method), pooled over base parameters × seeds: the normalised error
(:func:`error_scale`), median and 90th percentile; coverage of the reported standard errors
(truth within 3σ); held-out torque RMS relative to each joint's torque RMS (median over seeds);
and the Cramér–Rao bound of the direct problem, σ_τ²(W_bᵀW_b)⁻¹ with W_b from the exact signals
on the identification samples the analysis used: the error quantiles an efficient unbiased
estimator would reach (from draws of N(0, CRB)) and the ratio RMS error / CRB std per parameter.

``--quick``: 3 seeds and 2 levels per sweep. ``--jobs``: worker processes. ``--plot-dir DIR``:
write ``noise_*.png`` there. Prints a Markdown section on stdout, progress on stderr.
"""

from __future__ import annotations

import os

# Before numpy is imported: the analysis solves many small problems; one BLAS thread per process
# halves its time on 2 cores.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import pickle
import sys
import tempfile
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid import AnalysisOptions, analyze
from legid.analysis import Analysis
from legid.options import DEFAULT_METHODS as METHODS
from legid.recording import ImuSamples, JointSamples
from legid.regressors import BaseMotion, LimbRegressor
from legid.sample_selection import moving_samples
from legid.schema import META_LIMBS, META_PROFILE, META_SEED
from recorder.mcap_writer import write_mcap
from recorder.scenarios import ScenarioConfig, SimulationResult, simulate
from recorder.sensors import PROFILES, SensorProfile, measure_imu, measure_joints

FloatArray = NDArray[np.float64]

LIMB = "LF"
FILTERS = ("savgol", "kalman")
DURATION_S = 20.0
#: The paper's experiment length, for the bound's comparison (identification on 1 − holdout).
PAPER_DURATION_S = 4.0
SEEDS, QUICK_SEEDS = 20, 3
COVERAGE_SIGMAS = 3.0
#: A base parameter whose |truth| is below this share of its kind's typical magnitude counts as
#: ~0: its error is judged against the typical magnitude instead of its own value.
NEAR_ZERO_FRACTION = 0.05
#: Draws of N(0, CRB) for the bound's error quantiles (quantile noise ≈ 1 % at the 90th).
CRB_DRAWS = 20_000
ENCODER_BITS = (17, 19, 21, 23)
FACTORS = (0.3, 1.0, 3.0)
QUICK_ENCODER_BITS = (17, 19)
QUICK_FACTORS = (1.0, 3.0)
SWEEPS = ("encoder", "torque", "imu")
REALISTIC = PROFILES["realistic"]


def log(message: str) -> None:
    """Progress on stderr (stdout is the Markdown section)."""
    print(message, file=sys.stderr, flush=True)


# ------------------------------------------------------------------ noise levels
@dataclass(frozen=True)
class NoiseLevel:
    """One level of one sweep.

    Attributes:
        sweep: ``"encoder"``, ``"torque"`` or ``"imu"``.
        value: the x value: encoder bits, or the factor applied to the realistic noise.
        label: for tables (``"19 bit"``, ``"×0.3"``).
        profile: the sensor profile of the level (``REALISTIC`` itself at the realistic level).
    """

    sweep: str
    value: float
    label: str
    profile: SensorProfile


def scaled_profile(base: SensorProfile, sweep: str, value: float) -> SensorProfile:
    """``base`` with one sensor changed; ``base`` itself when nothing changes.

    Args:
        base: the profile to start from (normally ``realistic``).
        sweep: ``"encoder"`` (``value`` = resolution [bit]), ``"torque"`` (``value`` = factor on
            the torque noise σ) or ``"imu"`` (``value`` = factor on the gyro and accelerometer
            noise densities and biases).
    """
    if sweep == "encoder":
        bits = round(value)
        if bits == base.encoder_bits:
            return base
        return replace(base, name=f"{base.name}-enc{bits}", encoder_bits=bits)
    if value == 1.0:
        return base
    if sweep == "torque":
        return replace(base, name=f"{base.name}-torque×{value:g}",
                       torque_noise=base.torque_noise * value)
    if sweep == "imu":
        return replace(
            base, name=f"{base.name}-imu×{value:g}",
            gyro_noise_density=base.gyro_noise_density * value,
            gyro_bias=base.gyro_bias * value,
            accel_noise_density=base.accel_noise_density * value,
            accel_bias=base.accel_bias * value,
        )
    raise ValueError(f"unknown sweep {sweep!r}; expected one of {SWEEPS}")


def noise_levels(*, quick: bool = False, base: SensorProfile = REALISTIC) -> list[NoiseLevel]:
    """Every level of the three sweeps (the realistic level appears once per sweep)."""
    bits = QUICK_ENCODER_BITS if quick else ENCODER_BITS
    factors = QUICK_FACTORS if quick else FACTORS
    levels = [NoiseLevel("encoder", b, f"{b} bit", scaled_profile(base, "encoder", b))
              for b in bits]
    for sweep in ("torque", "imu"):
        levels += [NoiseLevel(sweep, f, f"×{f:g}", scaled_profile(base, sweep, f))
                   for f in factors]
    return levels


def measure(
    truth: SimulationResult, prof: SensorProfile, seed: int
) -> tuple[JointSamples, ImuSamples]:
    """The joint and IMU streams of the exact recording ``truth`` measured through ``prof``.

    Same draws in the same order as ``recorder.scenarios.simulate`` (torque noise, gyro bias,
    accelerometer bias, gyro noise, accelerometer noise) from ``default_rng(seed)``, so levels of
    one seed share their random numbers (paired comparisons).
    """
    rng = np.random.default_rng(seed)
    t_ns = truth.joints.t_ns
    dt = float(np.median(np.diff(t_ns))) * 1e-9
    q, dq, tau = measure_joints(truth.q, truth.dq, truth.tau, prof, rng, dt)
    rows = np.searchsorted(t_ns, truth.imu.t_ns)
    rate_hz = 1e9 / float(np.median(np.diff(truth.imu.t_ns)))
    gyro, accel = measure_imu(truth.omega[rows], truth.specific_force[rows], prof, rng, rate_hz)
    joints = JointSamples(t_ns, truth.joints.names, q, dq, tau)
    imu = replace(truth.imu, angular_velocity=gyro, linear_acceleration=accel)
    return joints, imu


def error_scale(true: FloatArray, kinds: Sequence[str]) -> FloatArray:
    """(n_b,) the scale each base parameter's error is divided by.

    ``|true|``, except for parameters that are ~0 (|true| below ``NEAR_ZERO_FRACTION`` of the
    typical magnitude of their kind), which get that typical magnitude: the RMS of |true| over
    the limb's base parameters of the same kind (``kinds``: the suffix of each base parameter's
    leading standard parameter, ``mc_x`` -> first moment, ``I_xy`` -> inertia, ``fv``...).
    """
    kind = np.array([k.split("_")[0] for k in kinds])
    scale = np.abs(true).astype(np.float64)
    for k in set(kind.tolist()):
        group = kind == k
        typical = float(np.sqrt(np.mean(true[group] ** 2)))
        near_zero = group & (np.abs(true) < NEAR_ZERO_FRACTION * typical)
        scale[near_zero] = typical
    return scale


# ------------------------------------------------------------------ one log
_TRUTH: SimulationResult | None = None


def _init_worker(truth: SimulationResult) -> None:
    global _TRUTH
    _TRUTH = truth


def _identification_rows(analysis: Analysis) -> NDArray[np.intp]:
    """Indices (into the conditioned signals) of the samples the methods identified from.

    The samples where every joint of the limb moves, a filter half-support away from slow
    samples, within the first ``n_identification`` samples: the subset of the pipeline's rows
    (each joint's own moving samples, ``legid.sample_selection``) common to every joint.
    """
    sig = analysis.inputs.signals
    limb = analysis.model.limb(LIMB)
    cols = [sig.joint_names.index(j) for j in limb.joints]
    rate_hz = 1.0 / float(np.median(np.diff(sig.t_s)))
    support_s = sig.settings.support_s()
    moving = moving_samples(sig.dq[:, cols], min_speed=analysis.options.min_speed,
                            margin=int(np.ceil(support_s * rate_hz)))
    return np.nonzero(moving.all(axis=1)[: analysis.n_identification])[0]


def _exact_information(analysis: Analysis, truth: SimulationResult) -> dict[str, Any]:
    """W_bᵀW_b of the exact signals on the identification samples (σ = 1), 20 s and 4 s."""
    limb = analysis.limbs[LIMB]
    rows = _identification_rows(analysis)
    k = np.searchsorted(truth.joints.t_ns, analysis.inputs.signals.t_ns[rows])
    assert np.array_equal(truth.joints.t_ns[k], analysis.inputs.signals.t_ns[rows])
    cols = [truth.joints.names.index(j) for j in limb.limb.joints]
    regressor = LimbRegressor(analysis.model, LIMB, friction=limb.dynamics.regressor.friction,
                              rotation=analysis.options.rotation)
    motion = BaseMotion(truth.omega[k], truth.omega_dot[k], truth.specific_force[k])
    W_b = limb.base.reduce(
        regressor.inverse_dynamics(truth.q[k][:, cols], truth.dq[k][:, cols],
                                   truth.ddq[k][:, cols], motion)
    )  # (N, n, n_b)
    assert limb.true_values is not None
    tau = truth.tau[k][:, cols]
    closure = float(np.sqrt(np.mean((W_b @ limb.true_values - tau) ** 2) / np.mean(tau**2)))
    t_s = (truth.joints.t_ns[k] - truth.joints.t_ns[0]) * 1e-9
    short = t_s < PAPER_DURATION_S * (1.0 - analysis.options.holdout)
    stacked, stacked_short = W_b.reshape(-1, W_b.shape[-1]), W_b[short].reshape(-1, W_b.shape[-1])
    return {
        "info": stacked.T @ stacked,
        "info_short": stacked_short.T @ stacked_short,
        "n_rows": int(rows.size),
        "n_rows_short": int(short.sum()),
        "closure": closure,
    }


def run_log(prof: SensorProfile, seed: int, with_information: bool) -> dict[str, Any]:
    """Measure, write, and analyze one log with both filters; the figures of every method."""
    truth = _TRUTH
    assert truth is not None, "call _init_worker first"
    joints, imu = measure(truth, prof, seed)
    metadata = {**truth.metadata, META_PROFILE: prof.name, META_SEED: str(seed)}
    out: dict[str, Any] = {"profile": prof.name, "seed": seed, "filters": {}}
    with tempfile.TemporaryDirectory(prefix="legid-noise-") as tmp:
        path = Path(tmp) / "log.mcap"
        write_mcap(path, joints=joints, imu=imu, urdf=truth.urdf, metadata=metadata,
                   truth=truth.truth, commanded=truth.commanded, base_pose=truth.base_pose)
        for filt in FILTERS:
            # The level's own residual IMU biases (1σ) go into the standard errors, as a user
            # passes their calibration's residual with --imu-bias-std (see docs/methods.md).
            analysis = analyze(path, AnalysisOptions(
                limbs=(LIMB,), filter=filt, imu_bias_std=(prof.gyro_bias, prof.accel_bias)))
            limb = analysis.limbs[LIMB]
            assert limb.true_values is not None and limb.torque_rms is not None
            base = limb.base
            settings = analysis.inputs.signals.settings
            rate_hz = 1.0 / float(np.median(np.diff(analysis.inputs.signals.t_s)))
            entry: dict[str, Any] = {
                "bandwidth_hz": settings.bandwidth_hz or float("nan"),
                "cutoff_hz": settings.cutoff_hz(rate_hz),
                "expressions": base.expressions(),
                "kinds": [base.standard_names[i].split(".")[-1] for i in base.independent],
                "true": limb.true_values,
                "methods": {},
            }
            for name, outcome in limb.methods.items():
                res = outcome.result
                assert outcome.holdout_rms is not None
                entry["methods"][name] = {
                    "estimates": res.estimates,
                    "std_errors": res.std_errors,
                    "condition_numbers": np.asarray(res.condition_numbers),
                    "holdout_relative": outcome.holdout_rms / limb.torque_rms,
                }
            if with_information:
                entry["information"] = _exact_information(analysis, truth)
            out["filters"][filt] = entry
    return out


# ------------------------------------------------------------------ statistics
@dataclass(frozen=True)
class CellStats:
    """Figures of one (level, filter, method) cell over its seeds."""

    median: float
    p90: float
    coverage: float
    holdout: FloatArray  # (n,) median over seeds of the relative held-out torque RMS
    condition: FloatArray  # median over seeds of each solve's condition number
    efficiency: float  # median over parameters of RMS error / CRB std
    systematic: float  # median over parameters of |mean error| / RMS error over seeds
    n_values: int
    n_missing: int


def cell_stats(
    runs: Sequence[dict[str, Any]], filt: str, method: str, crb_std: FloatArray | None
) -> CellStats:
    """Pool one method's errors over parameters × seeds (see the module docstring)."""
    ref = runs[0]["filters"][filt]
    errors, covered, hold, cond, sq = [], [], [], [], []  # sq: signed errors, same structure
    same = 0
    for run in runs:
        f = run["filters"][filt]
        m = f["methods"][method]
        scale = error_scale(f["true"], f["kinds"])
        err = m["estimates"] - f["true"]
        ok = np.isfinite(err)
        errors.append(np.abs(err[ok]) / scale[ok])
        se = m["std_errors"][ok]
        covered.append(np.abs(err[ok]) <= COVERAGE_SIGMAS * se)
        hold.append(m["holdout_relative"])
        cond.append(m["condition_numbers"])
        if f["expressions"] == ref["expressions"]:
            sq.append(err)
            same += 1
    pooled = np.concatenate(errors)
    efficiency = systematic = float("nan")
    if sq:
        signed = np.array(sq)
        rmse = np.sqrt(np.nanmean(signed**2, axis=0))
        systematic = float(np.nanmedian(np.abs(np.nanmean(signed, axis=0)) / rmse))
        if crb_std is not None:
            efficiency = float(np.nanmedian(rmse / crb_std))
    n_total = sum(len(run["filters"][filt]["true"]) for run in runs)
    return CellStats(
        median=float(np.median(pooled)),
        p90=float(np.percentile(pooled, 90)),
        coverage=float(np.mean(np.concatenate(covered))),
        holdout=np.median(np.array(hold), axis=0),
        condition=np.median(np.array(cond), axis=0),
        efficiency=efficiency,
        systematic=systematic,
        n_values=int(pooled.size),
        n_missing=n_total - int(pooled.size),
    )


def crb(information: FloatArray, sigma: float) -> FloatArray:
    """Cramér–Rao covariance σ²(W_bᵀW_b)⁻¹ [SI²] of the direct problem for white torque noise σ."""
    return np.asarray(sigma**2 * np.linalg.inv(information), dtype=np.float64)


def crb_quantiles(cov: FloatArray, scale: FloatArray, seed: int = 0) -> tuple[float, float]:
    """Median and 90th percentile of |x| / scale pooled over parameters, x ~ N(0, cov)."""
    vals, vecs = np.linalg.eigh(cov)
    root = vecs * np.sqrt(np.clip(vals, 0.0, None))
    draws = np.random.default_rng(seed).standard_normal((CRB_DRAWS, cov.shape[0])) @ root.T
    pooled = (np.abs(draws) / scale).ravel()
    return float(np.median(pooled)), float(np.percentile(pooled, 90))


# ------------------------------------------------------------------ the study
def run_study(
    levels: Sequence[NoiseLevel], seeds: int, jobs: int, truth: SimulationResult
) -> dict[str, list[dict[str, Any]]]:
    """profile name -> the runs of every seed (each unique profile analyzed once per seed)."""
    profiles = {lvl.profile.name: lvl.profile for lvl in levels}
    tasks = [(p, s, s == 0) for p in profiles.values() for s in range(seeds)]
    results: dict[str, list[dict[str, Any]]] = {name: [] for name in profiles}
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker,
                             initargs=(truth,)) as pool:
        futures = [pool.submit(run_log, *task) for task in tasks]
        for i, fut in enumerate(futures, 1):
            run = fut.result()
            results[run["profile"]].append(run)
            if i % max(1, len(tasks) // 20) == 0 or i == len(tasks):
                log(f"  {i}/{len(tasks)} logs analyzed ({time.perf_counter() - start:.0f} s)")
    for runs in results.values():
        runs.sort(key=lambda r: r["seed"])
    return results


def summarize(
    levels: Sequence[NoiseLevel], results: dict[str, list[dict[str, Any]]]
) -> dict[tuple[str, float, str, str], dict[str, Any]]:
    """(sweep, value, filter, method or "crb") -> figures."""
    table: dict[tuple[str, float, str, str], dict[str, Any]] = {}
    for lvl in levels:
        runs = results[lvl.profile.name]
        for filt in FILTERS:
            ref = runs[0]["filters"][filt]
            info = ref["information"]
            cov = crb(info["info"], lvl.profile.torque_noise)
            std = np.sqrt(np.diag(cov))
            scale = error_scale(ref["true"], ref["kinds"])
            med, p90 = crb_quantiles(cov, scale)
            med4, p904 = crb_quantiles(crb(info["info_short"], lvl.profile.torque_noise), scale)
            table[(lvl.sweep, lvl.value, filt, "crb")] = {
                "median": med, "p90": p90, "median_4s": med4, "p90_4s": p904,
                "n_rows": info["n_rows"], "n_rows_4s": info["n_rows_short"],
                "closure": info["closure"],
            }
            for method in METHODS:
                table[(lvl.sweep, lvl.value, filt, method)] = {
                    "stats": cell_stats(runs, filt, method, std)
                }
    return table


def _pct(x: float) -> str:
    return f"{100 * x:.2f}%" if x < 0.1 else f"{100 * x:.1f}%"


def markdown(
    levels: Sequence[NoiseLevel],
    table: dict[tuple[str, float, str, str], dict[str, Any]],
    results: dict[str, list[dict[str, Any]]],
    *,
    seeds: int,
    joints: Sequence[str],
    wall_s: float,
    jobs: int,
) -> str:
    """The benchmark's Markdown section."""
    out = [
        "## Noise study (limb LF, 20 s hang logs, Table II torques)\n",
        f"{seeds} seeds per level; error = |estimate − truth| / scale (scale = |truth|, or the "
        f"typical magnitude of the parameter's kind where |truth| < {NEAR_ZERO_FRACTION:g} of "
        "it); median and p90 over base parameters × seeds; coverage = share within "
        f"{COVERAGE_SIGMAS:g} reported σ; held-out = torque RMS error / torque RMS per joint "
        f"({', '.join(joints)}), median over seeds; RMSE/CRB = median over parameters of the RMS "
        "error over seeds divided by the Cramér–Rao std (1 = efficient); systematic = median over "
        "parameters of |mean error| / RMS error over seeds (pure noise: about "
        f"{0.674 / np.sqrt(seeds):.2f}; 1 = all bias). `CRB` rows: the error quantiles of an "
        "efficient unbiased estimator of the direct problem (torque noise only).\n",
    ]
    for sweep in SWEEPS:
        out.append(f"\n### {sweep} sweep\n")
        out.append("| level | filter | method | median | p90 | coverage | held-out "
                   "| RMSE/CRB | systematic |")
        out.append("|---|---|---|---|---|---|---|---|---|")
        for lvl in (v for v in levels if v.sweep == sweep):
            for filt in FILTERS:
                c = table[(sweep, lvl.value, filt, "crb")]
                out.append(f"| {lvl.label} | {filt} | CRB | {_pct(c['median'])} | "
                           f"{_pct(c['p90'])} | | | 1 | |")
                for method in METHODS:
                    s: CellStats = table[(sweep, lvl.value, filt, method)]["stats"]
                    hold = " / ".join(_pct(h) for h in s.holdout)
                    miss = f" ({s.n_missing} NaN)" if s.n_missing else ""
                    out.append(
                        f"| {lvl.label} | {filt} | {method} | {_pct(s.median)}{miss} | "
                        f"{_pct(s.p90)} | {_pct(s.coverage)} | {hold} | {s.efficiency:.1f} | "
                        f"{s.systematic:.2f} |"
                    )
    out.append("\n### Joint filter chosen by the bandwidth rule (median over seeds)\n")
    out.append("| sweep | level | savgol: bandwidth / cutoff [Hz] | "
               "kalman: bandwidth / cutoff [Hz] |")
    out.append("|---|---|---|---|")
    for lvl in levels:
        cells = []
        for filt in FILTERS:
            runs = results[lvl.profile.name]
            bw = np.median([r["filters"][filt]["bandwidth_hz"] for r in runs])
            fc = np.median([r["filters"][filt]["cutoff_hz"] for r in runs])
            cells.append(f"{bw:.1f} / {fc:.1f}")
        out.append(f"| {lvl.sweep} | {lvl.label} | " + " | ".join(cells) + " |")
    realistic = next(v for v in levels if v.profile is REALISTIC)
    out.append("\n### Condition numbers at `realistic` (median over seeds; E-B: links 1..4)\n")
    out.append("| filter | " + " | ".join(METHODS) + " |")
    out.append("|---|" + "---|" * len(METHODS))
    for filt in FILTERS:
        cells = []
        for method in METHODS:
            s = table[(realistic.sweep, realistic.value, filt, method)]["stats"]
            cells.append(", ".join(f"{x:.0f}" for x in s.condition))
        out.append(f"| {filt} | " + " | ".join(cells) + " |")
    c = table[(realistic.sweep, realistic.value, "savgol", "crb")]
    out.append(
        f"\n### Record length (Cramér–Rao bound at `realistic`, savgol rows)\n\n"
        f"| log | identification rows | CRB median | CRB p90 |\n|---|---|---|---|\n"
        f"| {PAPER_DURATION_S:g} s (paper) | {c['n_rows_4s']} | {_pct(c['median_4s'])} | "
        f"{_pct(c['p90_4s'])} |\n"
        f"| {DURATION_S:g} s | {c['n_rows']} | {_pct(c['median'])} | {_pct(c['p90'])} |\n\n"
        f"Exact signals close the model to {c['closure']:.1e} (relative torque RMS of "
        "W_b δ_b − τ), so the bound's W_b is the model's own.\n"
    )
    out.append(f"\nWall time {wall_s / 60:.1f} min with {jobs} worker process(es).\n")
    return "\n".join(out)


def _ticks(ax: Any, xs: Sequence[float], *, log_x: bool) -> None:
    """Ticks at the levels themselves, labelled plainly."""
    if log_x:
        ax.set_xscale("log")
    ax.set_xticks(list(xs))
    ax.set_xticklabels([f"{x:g}" for x in xs])
    if log_x:
        ax.xaxis.set_minor_formatter("")


def plots(
    levels: Sequence[NoiseLevel],
    table: dict[tuple[str, float, str, str], dict[str, Any]],
    plot_dir: Path,
) -> list[Path]:
    """``noise_sweeps.png`` (median and p90 error vs level, with the CRB) and
    ``noise_coverage.png`` (coverage vs level)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plot_dir.mkdir(parents=True, exist_ok=True)
    colors = dict(zip(METHODS, ("C0", "C1", "C2", "C3"), strict=True))
    style = {"savgol": "-", "kalman": "--"}
    xlabel = {"encoder": "encoder resolution [bit]", "torque": "torque noise × realistic",
              "imu": "IMU noise and bias × realistic"}
    written = []

    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), sharey="row")
    for col, sweep in enumerate(SWEEPS):
        xs = [v.value for v in levels if v.sweep == sweep]
        for row, key in enumerate(("median", "p90")):
            ax = axes[row, col]
            for filt in FILTERS:
                for method in METHODS:
                    ys = [getattr(table[(sweep, x, filt, method)]["stats"], key) for x in xs]
                    ax.plot(xs, ys, style[filt], color=colors[method], marker="o", ms=3,
                            label=f"{method} ({filt})")
                ys = [table[(sweep, x, filt, "crb")][key] for x in xs]
                ax.plot(xs, ys, style[filt], color="k", lw=2, label=f"CRB ({filt} rows)")
            ax.set_yscale("log")
            _ticks(ax, xs, log_x=sweep != "encoder")
            ax.grid(True, which="both", alpha=0.3)
            ax.set_xlabel(xlabel[sweep])
            if col == 0:
                ax.set_ylabel(f"{key} normalised error")
    axes[0, 0].legend(fontsize=7, ncol=2)
    fig.suptitle("LF base parameters: error vs sensor noise (20 s hang; others at realistic)")
    fig.tight_layout()
    path = plot_dir / "noise_sweeps.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), sharey=True)
    for col, sweep in enumerate(SWEEPS):
        xs = [v.value for v in levels if v.sweep == sweep]
        ax = axes[col]
        for filt in FILTERS:
            for method in METHODS:
                ys = [100 * table[(sweep, x, filt, method)]["stats"].coverage for x in xs]
                ax.plot(xs, ys, style[filt], color=colors[method], marker="o", ms=3,
                        label=f"{method} ({filt})")
        ax.axhline(99.7, color="k", lw=1, ls=":")
        _ticks(ax, xs, log_x=sweep != "encoder")
        ax.set_xlabel(xlabel[sweep])
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("truth within 3σ [%]")
    axes[0].legend(fontsize=7, ncol=2)
    fig.suptitle("Coverage of the reported standard errors (dotted: 99.7 % if calibrated)")
    fig.tight_layout()
    path = plot_dir / "noise_coverage.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_noise")
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_SEEDS} seeds, 2 levels")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per level")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--plot-dir", type=Path, default=None, help="write noise_*.png here")
    parser.add_argument("--save-raw", type=Path, default=None,
                        help="pickle every run's figures here (to re-tabulate with --from-raw)")
    parser.add_argument("--from-raw", type=Path, default=None,
                        help="tabulate a --save-raw file instead of running")
    args = parser.parse_args(argv)
    levels = noise_levels(quick=args.quick)
    start = time.perf_counter()
    if args.from_raw is not None:
        with args.from_raw.open("rb") as stream:
            raw = pickle.load(stream)
    else:
        seeds = args.seeds or (QUICK_SEEDS if args.quick else SEEDS)
        log(f"simulating {DURATION_S:g} s of hang (ideal) ...")
        truth = simulate(ScenarioConfig(scenario="hang", profile="ideal", duration_s=DURATION_S))
        n_profiles = len({lvl.profile.name for lvl in levels})
        log(f"analyzing {n_profiles} profiles × {seeds} seeds × {len(FILTERS)} filters ...")
        raw = {
            "results": run_study(levels, seeds, args.jobs, truth),
            "seeds": seeds,
            "joints": json.loads(truth.metadata[META_LIMBS])[LIMB],
            "wall_s": time.perf_counter() - start,
            "jobs": args.jobs,
        }
        if args.save_raw is not None:
            with args.save_raw.open("wb") as stream:
                pickle.dump(raw, stream)
    table = summarize(levels, raw["results"])
    text = markdown(levels, table, raw["results"], seeds=raw["seeds"], joints=raw["joints"],
                    wall_s=raw["wall_s"], jobs=raw["jobs"])
    print(text)
    if args.plot_dir is not None:
        for path in plots(levels, table, args.plot_dir):
            log(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
