"""Accuracy of the four identification methods on paper16 (issue 5's accuracy targets).

Measured in one run, every recording made here with ``recorder.scenarios.record`` in a temporary
folder (except the two shipped ones), every figure computed against the truth the recording
carries (``legid.truth``):

1. *ideal hang*: the shipped ``recordings/paper16_hang.mcap`` (Table II torques, 4 s) and 4 s
   multisine recordings of a few seeds (under the ideal profile the Table II motion does not
   depend on the seed; the multisine phases do). Every limb, every method: the worst
   |error| / max(1 %·|true|, 1e-3) and the number of base parameters beyond that tolerance,
   the Coulomb coefficients separately.
2. *realistic hang*, 20 s logs, S seeds (sensor noise differs, the motion only by the drives'
   0.005 N·m torque noise), limb LF,
   both filters: coverage (truth within 3 reported standard errors), std of z = error / standard
   error, relative errors, held-out torque RMS relative to each joint's torque RMS, and how much
   of the error is systematic (|mean over seeds| / std over seeds).
3. *shake vs hang* (ideal and realistic, 20 s, LF, direct and E-B): the identification error
   E = RMS over hang's base parameters of error / tolerance (shake estimates are mapped onto
   hang's base parameters, whose span they contain), and the ablations ``rotation=False`` and
   ``use_imu=False`` on shake, as ratios.
4. *paper comparison* (paper16 LF): Table III's relative errors beside ours, and the condition
   numbers beside the paper's.

``--quick``: fewer seeds (1 ideal multisine, 3 realistic, 2 shake) with the same log durations.
Measured: 615 s on the shared 2-core machine under load (``--quick`` with 2 seeds: 50 s).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from legid import AnalysisOptions, analyze
from legid.analysis import LimbAnalysis
from legid.friction import FrictionModel
from legid.options import DEFAULT_METHODS as METHODS
from legid.schema import inertial_parameter_name, joint_parameter_name
from recorder.scenarios import ScenarioConfig, record
from recorder.sensors import PROFILES

FloatArray = NDArray[np.float64]

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "recordings" / "paper16_hang.mcap"
SHIPPED_REALISTIC = ROOT / "recordings" / "paper16_hang_realistic.mcap"
#: The issue's tolerance: max(REL_TOL·|true|, ABS_TOL) per base parameter.
REL_TOL = 0.01
ABS_TOL = 1e-3
#: Coverage: truth within this many reported standard errors.
COVERAGE_SIGMAS = 3.0
IDEAL_DURATION_S = 4.0
REALISTIC_DURATION_S = 20.0
LF = ("LF",)
#: The realistic IMU's residual biases after calibration (1σ per axis), for the standard errors.
REALISTIC_IMU_BIAS = (PROFILES["realistic"].gyro_bias, PROFILES["realistic"].accel_bias)
DECOUPLED_METHODS = ("direct", "eb")

#: Table III of the paper: (leading term, real value, E-B, no-acc E-B, direct); None = "-".
#: The leading term is (link 1..4, suffix) of the standard parameter that leads the expression.
PAPER_TABLE_III: tuple[tuple[tuple[int, str], float, float, float, float | None], ...] = (
    ((1, "I_xx"), 0.0514, 1.2543, 3.1146, 1.5660),
    ((1, "mc_y"), 0.0, -0.0229, 0.0517, -0.0246),
    ((1, "mc_z"), 0.8038, 0.3655, 1.5395, 3.6128),
    ((1, "fv"), 1.0, 0.8668, 1.2139, 1.4466),
    ((1, "fc"), 1.0, 0.0788, -0.9823, 0.1621),
    ((2, "I_xx"), 0.6597, 0.5525, 2.6177, 0.1566),
    ((2, "I_yy"), 1.5334, 1.5294, 1.8208, None),
    ((2, "I_xy"), 0.0, 0.009, -0.1372, 0.5845),
    ((2, "I_xz"), 0.0, -0.0233, -1.0949, 0.1819),
    ((2, "I_yz"), 0.0, 0.027, -0.2681, -0.2286),
    ((2, "mc_x"), 0.0, 0.0637, -0.0603, 1.2700),
    ((2, "mc_z"), 2.797, 2.8316, 3.8579, 1.4795),
    ((2, "fv"), 1.0, 0.9926, 2.0525, 1.5515),
    ((2, "fc"), 1.0, -0.079, -1.4671, 0.2162),
    ((3, "I_xx"), 0.6008, 0.8664, 0.6686, 0.2187),
    ((3, "I_yy"), 1.1305, 1.1059, 1.0938, None),
    ((3, "I_xy"), 0.0, 0.059, -0.0094, 0.3997),
    ((3, "I_xz"), 0.0, 0.4075, 0.1381, -0.3819),
    ((3, "I_yz"), 0.0, 0.0624, -0.0114, -0.3593),
    ((3, "mc_x"), 0.0, -0.0062, -0.0138, -1.1099),
    ((3, "mc_z"), 2.06, 2.0668, 2.0434, 1.0800),
    ((3, "fv"), 1.0, 0.9296, 0.9511, 0.6429),
    ((3, "fc"), 1.0, -0.0157, 0.0949, -0.4694),
    ((4, "I_xx"), 0.2435, 0.1903, 0.1799, 0.7574),
    ((4, "I_yy"), 0.2454, 0.2349, 0.2393, None),
    ((4, "I_xy"), 0.0, 0.0203, 0.0191, 0.1144),
    ((4, "I_xz"), 0.0, 0.0064, 0.0458, -0.1110),
    ((4, "I_yz"), 0.0, 0.0195, 0.0065, 0.0053),
    ((4, "mc_x"), 0.0, -0.0017, 0.0007, 0.2672),
    ((4, "mc_z"), 0.91428, 0.9166, 0.9109, 0.4931),
    ((4, "fv"), 1.0, 0.9942, 0.9921, 1.1246),
    ((4, "fc"), 1.0, -0.0567, 0.0058, -0.1625),
)
#: The paper's condition numbers (§4): E-B per link 1..4, E-B no-acc per link, direct.
PAPER_CONDITION: dict[str, tuple[float, ...]] = {
    "eb": (32.0, 38.0, 50.0, 24.0),
    "eb_accfree": (600.0, 551.0, 736.0, 197.0),
    "direct": (72.0,),
}


def log(message: str) -> None:
    """Progress on stderr (stdout is the Markdown section)."""
    print(message, file=sys.stderr, flush=True)


def tolerance(true: FloatArray) -> FloatArray:
    """(n_b,) the issue's tolerance max(1 %·|true|, 1e-3) [SI]."""
    return np.maximum(REL_TOL * np.abs(true), ABS_TOL)


def relative_error(estimate: FloatArray, true: FloatArray) -> FloatArray:
    """(n_b,) |error| / max(|true|, 1e-3): relative, with an absolute floor for tiny truths."""
    return np.asarray(np.abs(estimate - true) / np.maximum(np.abs(true), ABS_TOL))


def truth(limb: LimbAnalysis) -> FloatArray:
    if limb.true_values is None:
        raise SystemExit(f"limb {limb.limb.name}: the recording carries no truth")
    return limb.true_values


def coulomb_mask(limb: LimbAnalysis) -> NDArray[np.bool_]:
    """(n_b,) True for base parameters that are exactly one joint's Coulomb coefficient."""
    base = limb.base
    names = [base.standard_names[i] for i in base.independent]
    single = np.count_nonzero(np.abs(base.combination) > 1e-12, axis=1) == 1
    return np.array([n.endswith(".fc") for n in names]) & single


def _record(folder: Path, name: str, **config: object) -> Path:
    path = folder / f"{name}.mcap"
    if not path.exists():
        start = time.perf_counter()
        record(ScenarioConfig(**config), path)  # type: ignore[arg-type]
        log(f"  recorded {path.name} in {time.perf_counter() - start:.1f} s")
    return path


def _fmt(x: float, digits: int = 3) -> str:
    if not np.isfinite(x):
        return "–"
    return f"{x:.{digits}g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.1e}"


# --------------------------------------------------------------------- 1. ideal hang
def ideal_section(folder: Path, seeds: Sequence[int]) -> tuple[str, dict[str, LimbAnalysis]]:
    """Markdown of section 1, and the shipped file's LF analysis (for section 4)."""
    runs = [("shipped `paper16_hang.mcap` (Table II)", SHIPPED)]
    for seed in seeds:
        runs.append((
            f"multisine, seed {seed}",
            _record(folder, f"ideal_multisine_{seed}", scenario="hang", profile="ideal",
                    seed=seed, duration_s=IDEAL_DURATION_S, excitation="multisine"),
        ))
    lines = [
        "## 1. Ideal hang: every limb, every method",
        "",
        f"Cell: worst |error| / max({REL_TOL:.0%}·|true|, {ABS_TOL:g}) over the limb's base "
        "parameters, and (in brackets) how many exceed 1; *fc*: the same over the Coulomb "
        f"coefficients of all limbs. Recordings of {IDEAL_DURATION_S:g} s at 1 kHz, savgol "
        "filter, hold-out 0.25.",
        "",
    ]
    shipped_lf: dict[str, LimbAnalysis] = {}
    header_done = False
    for label, path in runs:
        start = time.perf_counter()
        result = analyze(path, AnalysisOptions())
        log(f"  analyzed {path.name} (all limbs) in {time.perf_counter() - start:.1f} s")
        if path == SHIPPED:
            shipped_lf["ideal"] = result.limbs["LF"]
        limbs = list(result.limbs)
        if not header_done:
            lines.append("| recording | method | " + " | ".join(limbs) + " | fc (all limbs) |")
            lines.append("|---|---|" + "---|" * (len(limbs) + 1))
            header_done = True
        for method in METHODS:
            cells = []
            fc_worst = 0.0
            for name in limbs:
                limb = result.limbs[name]
                true = truth(limb)
                est = limb.methods[method].result.estimates
                ratio = np.abs(est - true) / tolerance(true)
                ratio = np.where(np.isfinite(ratio), ratio, np.inf)
                misses = int(np.count_nonzero(ratio > 1.0))
                cells.append(f"{_fmt(float(ratio.max()), 2)} ({misses}/{ratio.size})")
                fc = coulomb_mask(limb)
                fc_worst = max(fc_worst, float(ratio[fc].max()) if fc.any() else 0.0)
            lines.append(
                f"| {label} | {method} | " + " | ".join(cells) + f" | {_fmt(fc_worst, 2)} |"
            )
    return "\n".join(lines) + "\n", shipped_lf


# --------------------------------------------------------------------- 2. realistic hang
@dataclass(frozen=True)
class SeedRun:
    """One realistic seed analyzed with one filter (limb LF)."""

    seed: int
    filter: str
    limb: LimbAnalysis


def realistic_runs(folder: Path, seeds: Sequence[int]) -> list[SeedRun]:
    runs = []
    for seed in seeds:
        path = _record(folder, f"realistic_hang_{seed}", scenario="hang", profile="realistic",
                       seed=seed, duration_s=REALISTIC_DURATION_S)
        for filt in ("savgol", "kalman"):
            start = time.perf_counter()
            result = analyze(path, AnalysisOptions(limbs=LF, filter=filt,
                                                   imu_bias_std=REALISTIC_IMU_BIAS))
            log(f"  analyzed {path.name} ({filt}) in {time.perf_counter() - start:.1f} s")
            runs.append(SeedRun(seed, filt, result.limbs["LF"]))
    return runs


def realistic_section(runs: Sequence[SeedRun]) -> str:
    n_seeds = len({r.seed for r in runs})
    lines = [
        f"## 2. Realistic hang: {n_seeds} seeds, {REALISTIC_DURATION_S:g} s logs, limb LF",
        "",
        "Same Table II torques for every seed; the sensor noise and the drives' small torque "
        "noise differ (`realistic` profile, calibrated IMU). *coverage*: share of seed × "
        "parameter with |error| ≤ 3 reported standard errors (target ≥ 95 %); *std z*: standard"
        " deviation of error / standard error (1 when calibrated); *rel. error*: |error| / "
        "max(|true|, 1e-3), median and 90th percentile over seeds × parameters; *systematic*: "
        "median over parameters of |mean error over seeds| / (std of the error over seeds) — "
        "above ~1 the error is a bias that repeats with every seed, which no residual-based "
        "standard error can reveal.",
        "",
        "| filter | method | coverage | std z | rel. error median | rel. error p90 | "
        "systematic | within tolerance |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for filt in ("savgol", "kalman"):
        subset = [r for r in runs if r.filter == filt]
        for method in METHODS:
            err = np.array([r.limb.methods[method].result.estimates - truth(r.limb)
                            for r in subset])
            se = np.array([r.limb.methods[method].result.std_errors for r in subset])
            true = truth(subset[0].limb)
            z = err / se
            rel = np.abs(err) / np.maximum(np.abs(true), ABS_TOL)
            systematic = np.abs(err.mean(axis=0)) / np.maximum(err.std(axis=0, ddof=1), 1e-300)
            within = np.mean(np.abs(err) <= tolerance(true))
            lines.append(
                f"| {filt} | {method} | {np.mean(np.abs(z) <= COVERAGE_SIGMAS):.1%} | "
                f"{np.nanstd(z):.2f} | {np.nanmedian(rel):.2%} | {np.nanpercentile(rel, 90):.2%} | "
                f"{np.median(systematic):.2f} | {within:.1%} |"
            )
    joints = runs[0].limb.limb.joints
    lines += [
        "",
        "Held-out torque RMS error / the joint's torque RMS (last 25 % of each log), median "
        "and worst over seeds (target ≤ 3 %):",
        "",
        "| filter | method | " + " | ".join(joints) + " |",
        "|---|---|" + "---|" * len(joints),
    ]
    for filt in ("savgol", "kalman"):
        subset = [r for r in runs if r.filter == filt]
        for method in METHODS:
            ratio = np.array([_holdout_ratio(r.limb, method) for r in subset])
            cells = [f"{np.median(ratio[:, j]):.2%} / {ratio[:, j].max():.2%}"
                     for j in range(len(joints))]
            lines.append(f"| {filt} | {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _holdout_ratio(limb: LimbAnalysis, method: str) -> FloatArray:
    outcome = limb.methods[method]
    if outcome.holdout_rms is None or limb.torque_rms is None:
        return np.full(len(limb.limb.joints), np.nan)
    return np.asarray(outcome.holdout_rms / limb.torque_rms)


# --------------------------------------------------------------------- 3. shake vs hang
def onto(reference: LimbAnalysis, other: LimbAnalysis, values: FloatArray) -> FloatArray:
    """``values`` of ``other``'s base parameters mapped onto ``reference``'s (n_b_ref,).

    With K_r = M K_o (M = K_r K_o⁺), δ_b,ref = M δ_b,other exactly when the rows of K_r lie in
    the span of K_o's (true when ``other`` sees at least the same excitation); NaN otherwise.
    """
    if reference.base.standard_names != other.base.standard_names:
        raise SystemExit("the two analyses use different standard parameters")
    K_r, K_o = reference.base.combination, other.base.combination
    M = K_r @ np.linalg.pinv(K_o)
    if np.max(np.abs(M @ K_o - K_r)) > 1e-8 * np.max(np.abs(K_r)):
        return np.full(K_r.shape[0], np.nan)
    finite = np.isfinite(values)
    if np.any(np.abs(M[:, ~finite]) > 1e-12):
        return np.full(K_r.shape[0], np.nan)
    return np.asarray(M[:, finite] @ values[finite])


def identification_error(reference: LimbAnalysis, limb: LimbAnalysis, method: str) -> float:
    """RMS over ``reference``'s base parameters of error / tolerance (dimensionless)."""
    true = truth(reference)
    est = onto(reference, limb, limb.methods[method].result.estimates)
    return float(np.sqrt(np.mean(((est - true) / tolerance(true)) ** 2)))


#: (label, scenario, rotation, use_imu)
VARIANTS: tuple[tuple[str, str, bool, bool], ...] = (
    ("hang", "hang", True, True),
    ("shake", "shake", True, True),
    ("shake, rotation=False", "shake", False, True),
    ("shake, use_imu=False", "shake", True, False),
)


def shake_section(folder: Path, seeds: Sequence[int],
                  realistic_hang: Sequence[SeedRun]) -> str:
    lines = [
        "## 3. Shake vs hang, and the decoupling ablations (limb LF, 20 s logs)",
        "",
        "E = RMS over hang's 32 base parameters of error / max(1 %·|true|, 1e-3); shake "
        "analyses are mapped onto hang's base parameters (their span contains hang's). "
        "*held-out*: median over joints of held-out torque RMS error / torque RMS. Ideal: one "
        "recording each (neither the Table II motion nor the shake motion depends on the seed); "
        f"realistic: median over seeds {', '.join(map(str, seeds))} (savgol).",
        "",
        "| profile | analysis | method | E | E / E(shake) | E(shake) / E(hang) | held-out |",
        "|---|---|---|---|---|---|---|",
    ]
    for profile in ("ideal", "realistic"):
        errors: dict[tuple[str, str], list[float]] = {}
        held: dict[tuple[str, str], list[float]] = {}
        use_seeds = [1] if profile == "ideal" else list(seeds)
        for seed in use_seeds:
            limbs: dict[str, LimbAnalysis] = {}
            for label, scenario, rotation, use_imu in VARIANTS:
                reuse = [r for r in realistic_hang if r.seed == seed and r.filter == "savgol"]
                if profile == "realistic" and label == "hang" and reuse:
                    limbs[label] = reuse[0].limb
                    continue
                path = _record(folder, f"{profile}_{scenario}_{seed}", scenario=scenario,
                               profile=profile, seed=seed, duration_s=REALISTIC_DURATION_S)
                start = time.perf_counter()
                # The ablations keep the friction model fixed (fv, fc): under a decoupling that
                # leaves terms out, the offset test would add fo to absorb part of their error
                # (``docs/results.md`` §3), and the estimates would not map onto hang's.
                ablated = not (rotation and use_imu)
                options = AnalysisOptions(limbs=LF, methods=DECOUPLED_METHODS,
                                          rotation=rotation, use_imu=use_imu,
                                          friction=FrictionModel() if ablated
                                          else FrictionModel.default())
                result = analyze(path, options)
                log(f"  analyzed {path.name} ({label}) in {time.perf_counter() - start:.1f} s")
                limbs[label] = result.limbs["LF"]
            for label, *_ in VARIANTS:
                for method in DECOUPLED_METHODS:
                    e = identification_error(limbs["hang"], limbs[label], method)
                    errors.setdefault((label, method), []).append(e)
                    held.setdefault((label, method), []).append(
                        float(np.median(_holdout_ratio(limbs[label], method))))
        for method in DECOUPLED_METHODS:
            e_hang = float(np.median(errors[("hang", method)]))
            e_shake = float(np.median(errors[("shake", method)]))
            for label, *_ in VARIANTS:
                e = float(np.median(errors[(label, method)]))
                vs_shake = "" if label == "hang" else f"{e / e_shake:.2f}×"
                vs_hang = f"{e_shake / e_hang:.2f}×" if label == "shake" else ""
                lines.append(
                    f"| {profile} | {label} | {method} | {_fmt(e)} | {vs_shake} | {vs_hang} | "
                    f"{float(np.median(held[(label, method)])):.3%} |"
                )
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------- 4. paper comparison
def _paper_error(estimate: float | None, true: float) -> str:
    if estimate is None:
        return "–"
    if true == 0.0:
        return f"{abs(estimate - true):.3g} (abs)"
    return f"{abs(estimate - true) / abs(true):.1%}"


def _our_error(estimate: float, true: float) -> str:
    if not np.isfinite(estimate):
        return "–"
    if abs(true) < ABS_TOL:
        return f"{abs(estimate - true):.2g} (abs)"
    return f"{abs(estimate - true) / abs(true):.2%}"


def _leading_index(limb: LimbAnalysis) -> dict[str, int]:
    base = limb.base
    return {base.standard_names[j]: i for i, j in enumerate(base.independent)}


def _leading_name(limb: LimbAnalysis, link: int, suffix: str) -> str:
    if suffix in ("fv", "fc"):
        return joint_parameter_name(limb.limb.joints[link - 1], suffix)
    return inertial_parameter_name(limb.limb.links[link - 1], suffix)


def paper_section(analyses: dict[str, LimbAnalysis],
                  realistic_20s: Sequence[SeedRun]) -> str:
    columns = [(label, m) for label in analyses for m in ("eb", "eb_accfree", "direct")]
    lines = [
        "## 4. Paper comparison: Table III of paper16 LF",
        "",
        "Relative error |estimate − true| / |true|; where the truth is 0 (paper) or below "
        "1e-3 (ours: the products of inertia I_xy) the absolute error, marked *(abs)*. Our robot "
        "matches the paper's masses and structure, not its (physically inconsistent) Real-value "
        "column, so only errors compare. Rows are matched by the standard parameter leading "
        "each expression (Table I). Ours: the shipped recordings, 4 s, savgol.",
        "",
        "| δb (paper) | leading term | paper E-B | paper no-acc E-B | paper direct | "
        + " | ".join(f"{label} {m}" for label, m in columns) + " |",
        "|---|---|---|---|---|" + "---|" * len(columns),
    ]
    paper_rel: dict[str, list[float]] = {"eb": [], "eb_accfree": [], "direct": []}
    ours_rel: dict[tuple[str, str], list[float]] = {c: [] for c in columns}
    eb_wins = {"paper": 0, **{label: 0 for label in analyses}}
    n_rows = 0
    for k, ((link, suffix), real, p_eb, p_free, p_direct) in enumerate(PAPER_TABLE_III, 1):
        any_limb = next(iter(analyses.values()))
        name = _leading_name(any_limb, link, suffix)
        cells = [_paper_error(v, real) for v in (p_eb, p_free, p_direct)]
        if real != 0.0:
            for key, v in (("eb", p_eb), ("eb_accfree", p_free), ("direct", p_direct)):
                if v is not None:
                    paper_rel[key].append(abs(v - real) / abs(real))
        if p_direct is not None and abs(p_eb - real) < abs(p_direct - real):
            eb_wins["paper"] += 1
        for label, m in columns:
            limb = analyses[label]
            index = _leading_index(limb).get(name)
            if index is None:
                cells.append("(no such base parameter)")
                continue
            true = float(truth(limb)[index])
            est = float(limb.methods[m].result.estimates[index])
            cells.append(_our_error(est, true))
            if abs(true) >= ABS_TOL and np.isfinite(est):
                ours_rel[(label, m)].append(abs(est - true) / abs(true))
        for label, limb in analyses.items():
            index = _leading_index(limb).get(name)
            if index is not None:
                true = float(truth(limb)[index])
                e_eb = abs(limb.methods["eb"].result.estimates[index] - true)
                e_direct = abs(limb.methods["direct"].result.estimates[index] - true)
                eb_wins[label] += int(e_eb < e_direct)
        n_rows += 1
        lines.append(f"| δb{k} | `{name.split('_', 1)[1]}` | " + " | ".join(cells) + " |")
    summary = [f"{np.median(paper_rel[m]):.1%}" for m in ("eb", "eb_accfree", "direct")]
    summary += [f"{np.median(ours_rel[c]):.2%}" for c in columns]
    lines.append("| median (relative rows) | | " + " | ".join(summary) + " |")
    with_direct = sum(row[4] is not None for row in PAPER_TABLE_III)
    lines += [
        "",
        "E-B closer to the truth than direct (absolute error), parameters out of "
        f"{n_rows}: paper {eb_wins['paper']} (of the {with_direct} "
        "where its direct column has a value); "
        + "; ".join(f"ours {label} {eb_wins[label]}" for label in analyses) + ".",
        "",
        "Condition numbers (unweighted, unscaled regressor, as the paper; E-B per link 1..4):",
        "",
        "| method | paper | " + " | ".join(f"ours {label}" for label in analyses)
        + " | ours realistic 20 s (median over seeds) |",
        "|---|---|" + "---|" * (len(analyses) + 1),
    ]
    seed_runs = [r for r in realistic_20s if r.filter == "savgol"]
    for method in ("eb", "eb_accfree", "direct", "direct_accfree"):
        paper = ", ".join(f"{c:g}" for c in PAPER_CONDITION.get(method, ())) or "–"
        ours = [", ".join(f"{c:.0f}" for c in analyses[label].methods[method].result
                          .condition_numbers) for label in analyses]
        med = np.median([r.limb.methods[method].result.condition_numbers for r in seed_runs],
                        axis=0) if seed_runs else np.array([])
        lines.append(f"| {method} | {paper} | " + " | ".join(ours) + " | "
                     + ", ".join(f"{c:.0f}" for c in med) + " |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------- main
def _seeds(count: int, start: int = 1) -> Iterable[int]:
    return range(start, start + count)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_accuracy",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer seeds (about 3 minutes)")
    parser.add_argument("--seeds", type=int, default=None,
                        help="realistic seeds (default 20, --quick 3)")
    args = parser.parse_args(argv)
    ideal_seeds = list(_seeds(1 if args.quick else 3))
    realistic_seeds = list(_seeds(args.seeds or (3 if args.quick else 20)))
    shake_seeds = list(_seeds(2 if args.quick else 5))
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="legid-bench-accuracy-") as tmp:
        folder = Path(tmp)
        log("1. ideal hang")
        ideal, shipped = ideal_section(folder, ideal_seeds)
        log("2. realistic hang")
        runs = realistic_runs(folder, realistic_seeds)
        realistic = realistic_section(runs)
        log("3. shake vs hang")
        shake = shake_section(folder, shake_seeds, runs)
        log("4. paper comparison")
        shipped["realistic"] = analyze(SHIPPED_REALISTIC, AnalysisOptions(limbs=LF)).limbs["LF"]
        paper = paper_section(shipped, runs)
    wall = time.perf_counter() - start
    print(
        "# Accuracy (issue 5)\n\n"
        f"`python -m benchmarks.bench_accuracy{' --quick' if args.quick else ''}`: "
        f"{len(realistic_seeds)} realistic seeds, {len(shake_seeds)} shake seeds, "
        f"{wall:.0f} s.\n\n" + "\n".join((ideal, realistic, shake, paper))
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
