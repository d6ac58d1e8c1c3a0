"""The ``consistent`` method against ``direct`` and the truth (issue 16), through the pipeline.

Every figure comes from ``legid.analyze`` with ``methods=("direct", "consistent")``: the same
rows, weights, errors-in-variables correction, IMU-bias term and held-out samples as ``direct``
(``legid.methods``); the priors go in as URDF files (``prior_urdf``). Measured in one run
(recordings made here with ``recorder.scenarios.record`` in a temporary folder, except the
shipped ideal log), limb LF of paper16 unless said otherwise:

1. *ideal*: the shipped ``recordings/paper16_hang.mcap``, every limb, the log's URDF as prior:
   worst |error| / max(1 %·|true|, 1e-3) over the base parameters, beside direct's.
2. *realistic hang*, 4 s and 20 s logs, S seeds (sensor noise differs, the Table II motion does
   not), IMU-bias term as in ``bench_accuracy``; priors: the log's URDF (inertials = the truth,
   joint friction 0) and a CAD-like prior (every body's mass and inertia about its CoM scaled by
   1 ± U(0.20, 0.25), signs and sizes seeded by the recording's seed, written into a URDF).
   Consistency of every body; base-parameter relative error (median, p90 over seeds ×
   parameters) of direct and consistent; held-out torque RMS error ratio consistent / direct
   per joint; the standard parameters (all 40 inertial ones, including those no base parameter
   contains) against the truth, beside the prior's; the worst mass ratio; the coverage of the
   reported standard errors; consistent's solve time per limb (CPU time of its solver calls
   inside the analysis: weight search, jackknife, IMU-bias refits).
3. *Panda (real data)*, ``../shared/external/panda-gaz2019``: the log written with the log
   contract (no IMU: fixed base), a URDF from the Panda's modified DH table with Gaz et al.'s
   feasible parameters p̂ (supplementary Tables VIII–IX) as inertials and prior; friction
   fv, fc, fo. Held-out torque error of direct, consistent and the prior itself.

``--quick``: 3 seeds instead of 20 (``--seeds N``: N). Run with ``OPENBLAS_NUM_THREADS=1``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import legid
import legid.identification.consistent as consistent_module
from legid.analysis import Analysis, LimbAnalysis
from legid.identification.consistent_problem import StandardLayout
from legid.identification.pseudo_inertia import inertia_tensor
from legid.identification.standard import StandardEstimate
from legid.options import AnalysisOptions
from legid.regressors import FrictionModel
from legid.urdf_writer import identified_urdf, urdf_values
from recorder.scenarios import ScenarioConfig, record
from recorder.sensors import PROFILES

FloatArray = NDArray[np.float64]
ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "recordings" / "paper16_hang.mcap"
PANDA = ROOT.parent / "shared" / "external" / "panda-gaz2019"
REALISTIC_IMU_BIAS = (PROFILES["realistic"].gyro_bias, PROFILES["realistic"].accel_bias)
ABS_FLOOR = 1e-3
METHODS = ("direct", "consistent")


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def relative(estimate: FloatArray, true: FloatArray) -> FloatArray:
    return np.asarray(np.abs(estimate - true) / np.maximum(np.abs(true), ABS_FLOOR))


def cad_prior(truth: FloatArray, names: tuple[str, ...], seed: int,
              off: tuple[float, float] = (0.20, 0.25)) -> FloatArray:
    """Every body's mass and inertia about its CoM scaled by 1 ± U(off) (seeded); (p,) in the
    order ``names`` (standard parameter names)."""
    rng = np.random.default_rng(1000 + seed)
    prior = np.array(truth, dtype=np.float64)
    for index in StandardLayout.from_names(names).inertial:
        phi = prior[index]
        m, c = phi[0], phi[1:4] / phi[0]
        shift = float(c @ c) * np.eye(3) - np.outer(c, c)
        inertia_c = inertia_tensor(phi) - m * shift
        a, b = rng.choice([-1.0, 1.0], 2) * rng.uniform(*off, 2)
        m2 = m * (1 + a)
        inertia = inertia_c * (1 + b) + m2 * shift
        prior[index] = [m2, *(m2 * c), inertia[0, 0], inertia[0, 1], inertia[1, 1],
                        inertia[0, 2], inertia[1, 2], inertia[2, 2]]
    return prior


def prior_urdf(urdf: str, names: tuple[str, ...], values: FloatArray, path: Path) -> Path:
    """Write ``urdf`` with the inertials ``values`` (named ``names``) as a prior URDF file; the
    joints' dynamics stay the URDF's."""
    inertial, _ = urdf_values(names, values)
    path.write_text(identified_urdf(urdf, inertial, {}).text, encoding="utf-8")
    return path


@contextlib.contextmanager
def solver_clock() -> Iterator[list[float]]:
    """CPU seconds spent in ``consistent``'s solver calls (``solve_consistent``, ``refit``)
    while the block runs, one entry per call (the pipeline imports them at call time)."""
    spent: list[float] = []
    originals = {name: getattr(consistent_module, name) for name in ("solve_consistent",
                                                                     "refit")}

    def timed(function: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            start = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                spent.append(time.process_time() - start)
        return call

    for name, function in originals.items():
        setattr(consistent_module, name, timed(function))
    try:
        yield spent
    finally:
        for name, function in originals.items():
            setattr(consistent_module, name, function)


def analyze(path: Path, options: AnalysisOptions) -> tuple[Analysis, float]:
    """The analysis with direct and consistent, and consistent's CPU seconds per limb."""
    with solver_clock() as spent:
        analysis = legid.analyze(path, dataclasses.replace(options, methods=METHODS))
    return analysis, sum(spent) / max(1, len(analysis.limbs))


def standard_of(limb: LimbAnalysis) -> StandardEstimate:
    standard = limb.methods["consistent"].result.standard
    assert standard is not None
    return standard


def true_standard(analysis: Analysis, names: tuple[str, ...]) -> FloatArray:
    truth = analysis.setup.log.truth
    assert truth is not None
    return np.array([float(truth[n]) for n in names])


# --------------------------------------------------------------------- 1. ideal
def ideal_section() -> str:
    analysis, seconds = analyze(SHIPPED, AnalysisOptions())
    lines = ["## 1. Ideal shipped log, every limb, URDF prior", "",
             "Worst |error| / max(1 %·|true|, 1e-3) over the limb's base parameters (target: "
             f"≤ 1 for every parameter, as direct). consistent's solver: {seconds:.2f} s CPU "
             "per limb.", "",
             "| limb | direct | consistent | bodies consistent | weight λ |",
             "|---|---|---|---|---|"]
    for name, limb in analysis.limbs.items():
        assert limb.true_values is not None
        true = limb.true_values
        tol = np.maximum(0.01 * np.abs(true), 1e-3)
        direct, cons = (limb.methods[m].result for m in METHODS)
        standard = standard_of(limb)
        lines.append(
            f"| {name} | {np.max(np.abs(direct.estimates - true) / tol):.3g} | "
            f"{np.max(np.abs(cons.estimates - true) / tol):.3g} | "
            f"{sum(b.consistent for b in standard.bodies)}/{len(standard.bodies)} | "
            f"{standard.weight.weight:.3g} |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------- 2. realistic
@dataclass
class Pool:
    """Figures pooled over seeds for one (duration, prior)."""

    consistent_runs: int = 0
    runs: int = 0
    direct_rel: list[FloatArray] = field(default_factory=list)
    rel: list[FloatArray] = field(default_factory=list)
    holdout_ratio: list[FloatArray] = field(default_factory=list)
    standard_rel: list[FloatArray] = field(default_factory=list)
    prior_rel: list[FloatArray] = field(default_factory=list)
    mass_ratio: list[float] = field(default_factory=list)
    covered: list[float] = field(default_factory=list)
    direct_covered: list[float] = field(default_factory=list)
    seconds: list[float] = field(default_factory=list)
    weights: list[float] = field(default_factory=list)
    margins: list[float] = field(default_factory=list)


def add_run(pool: Pool, analysis: Analysis, seconds: float) -> None:
    limb = analysis.limbs["LF"]
    assert limb.true_values is not None
    direct, cons = (limb.methods[m] for m in METHODS)
    assert direct.holdout_rms is not None and cons.holdout_rms is not None
    standard = standard_of(limb)
    true = limb.true_values
    truth = true_standard(analysis, standard.names)
    layout = StandardLayout.from_names(standard.names)
    inertial = layout.inertial.reshape(-1)
    pool.runs += 1
    pool.consistent_runs += int(standard.consistent)
    pool.margins.append(min(b.triangle_margin for b in standard.bodies))
    pool.direct_rel.append(relative(direct.result.estimates, true))
    pool.rel.append(relative(cons.result.estimates, true))
    pool.holdout_ratio.append(cons.holdout_rms / direct.holdout_rms)
    pool.standard_rel.append(relative(standard.values[inertial], truth[inertial]))
    pool.prior_rel.append(relative(standard.prior[inertial], truth[inertial]))
    masses = standard.values[layout.inertial[:, 0]] / truth[layout.inertial[:, 0]]
    pool.mass_ratio.append(float(np.max(np.maximum(masses, 1 / masses))))
    pool.covered.append(float(np.mean(np.abs(cons.result.estimates - true)
                                      <= 3 * cons.result.std_errors)))
    pool.direct_covered.append(float(np.mean(np.abs(direct.result.estimates - true)
                                             <= 3 * direct.result.std_errors)))
    pool.seconds.append(seconds)
    pool.weights.append(standard.weight.weight)


def realistic_section(folder: Path, seeds: list[int]) -> str:
    pools: dict[tuple[float, str], Pool] = {}
    joints: tuple[str, ...] = ()
    options = AnalysisOptions(limbs=("LF",), imu_bias_std=REALISTIC_IMU_BIAS)
    for duration in (4.0, 20.0):
        for seed in seeds:
            path = folder / f"realistic_{duration:g}s_{seed}.mcap"
            start = time.perf_counter()
            record(ScenarioConfig(scenario="hang", profile="realistic", seed=seed,
                                  duration_s=duration), path)
            analysis, seconds = analyze(path, options)
            add_run(pools.setdefault((duration, "URDF"), Pool()), analysis, seconds)
            limb = analysis.limbs["LF"]
            joints = limb.limb.joints
            names = standard_of(limb).names
            cad = prior_urdf(analysis.model.urdf, names,
                             cad_prior(true_standard(analysis, names), names, seed),
                             folder / f"cad_{seed}.urdf")
            analysis, seconds = analyze(path, dataclasses.replace(options, prior_urdf=str(cad)))
            add_run(pools.setdefault((duration, "CAD ±20–25 %"), Pool()), analysis, seconds)
            path.unlink()
            log(f"  {duration:g} s seed {seed}: {time.perf_counter() - start:.1f} s")
    lines = [
        f"## 2. Realistic hang, limb LF, {len(seeds)} seeds", "",
        "*rel. error*: |error| / max(|true|, 1e-3), median / p90 over seeds × base parameters. "
        "*held-out*: consistent / direct held-out torque RMS error per joint, median and worst "
        "over seeds × joints (target ≤ 1.1). *standard*: the 40 inertial standard parameters "
        "against the truth (median / p90 relative error), beside the prior's own error. "
        "*mass ratio*: worst over seeds × bodies of max(m/m_true, m_true/m) (target < 1.5). "
        "*coverage*: truth within 3 reported standard errors. *solve*: consistent's solver CPU "
        "seconds per limb inside the analysis.", "",
        "| log | prior | consistent runs | min triangle margin | rel. error direct | "
        "rel. error consistent | held-out ratio | standard: consistent | standard: prior | "
        "mass ratio | coverage (direct) | λ median | solve [s] median / max |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (duration, label), pool in pools.items():
        d, c = np.concatenate(pool.direct_rel), np.concatenate(pool.rel)
        h = np.array(pool.holdout_ratio)
        s, pr = np.concatenate(pool.standard_rel), np.concatenate(pool.prior_rel)
        lines.append(
            f"| {duration:g} s | {label} | {pool.consistent_runs}/{pool.runs} | "
            f"{min(pool.margins):.3g} | {np.median(d):.2%} / {np.percentile(d, 90):.1%} | "
            f"{np.median(c):.2%} / {np.percentile(c, 90):.1%} | "
            f"{np.median(h):.3f} / {h.max():.3f} | "
            f"{np.median(s):.1%} / {np.percentile(s, 90):.1%} | "
            f"{np.median(pr):.1%} / {np.percentile(pr, 90):.1%} | {max(pool.mass_ratio):.3f} | "
            f"{np.mean(pool.covered):.1%} ({np.mean(pool.direct_covered):.1%}) | "
            f"{np.median(pool.weights):.3g} | "
            f"{np.median(pool.seconds):.2f} / {max(pool.seconds):.2f} |")
    lines += ["", "Held-out ratio per joint (worst over seeds):", "",
              "| log | prior | " + " | ".join(joints) + " |", "|---|---|" + "---|" * len(joints)]
    for (duration, label), pool in pools.items():
        worst = np.array(pool.holdout_ratio).max(axis=0)
        lines.append(f"| {duration:g} s | {label} | " + " | ".join(f"{w:.3f}" for w in worst)
                     + " |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------- 3. Panda
#: Craig (modified) DH of the Panda, (a_{i-1}, d_i, α_{i-1}) per joint [m, m, rad].
def panda_log(folder: Path) -> Path:
    """The Gaz et al. Panda run as a log-contract MCAP (``examples/panda_gaz2019.py``)."""
    from benchmarks.bench_real_data import panda_example

    path = folder / "panda_gaz2019.mcap"
    panda_example().write_log(path, data=PANDA, force=True)
    return path


def panda_section(folder: Path) -> str:
    if not PANDA.exists():
        return "## 3. Panda\n\nskipped: ../shared/external/panda-gaz2019 is absent\n"
    path = panda_log(folder)
    # Seven joints rarely all move at once: every sample is used (min_speed=0).
    options = AnalysisOptions(friction=FrictionModel(viscous=True, coulomb=True, offset=True),
                              min_speed=0.0)
    analysis, seconds = analyze(path, options)
    (name, limb), = analysis.limbs.items()
    direct, cons = (limb.methods[m] for m in METHODS)
    standard = standard_of(limb)
    prior = standard.prior  # the URDF's: Gaz's p̂
    assert direct.holdout_rms is not None and cons.holdout_rms is not None
    assert limb.torque_rms is not None
    prior_holdout = _panda_prior_holdout(analysis, limb, prior)
    held = {"direct": direct.holdout_rms, "consistent": cons.holdout_rms,
            "prior (Gaz p̂, our friction 0)": prior_holdout}
    joints = limb.limb.joints
    lines = [
        "## 3. Panda, real data (Gaz et al. 2019)", "",
        f"Limb {name}: {direct.result.n_samples} identification samples, "
        f"{len(limb.base.names)} base parameters; consistent: "
        f"{sum(b.consistent for b in standard.bodies)}/{len(standard.bodies)} bodies "
        f"consistent, λ = {standard.weight.weight:.3g}, shift {standard.weight.shift:.2f} σ, "
        f"solver {seconds:.2f} s CPU. Held-out torque RMS error [N·m] (last 25 % of the run) "
        "and ratio to direct's:", "",
        "| estimate | " + " | ".join(joints) + " |", "|---|" + "---|" * len(joints),
        "| torque RMS | " + " | ".join(f"{v:.3g}" for v in limb.torque_rms) + " |",
    ]
    for label, value in held.items():
        lines.append(f"| {label} | " + " | ".join(
            f"{v:.3g} ({v / d:.2f}×)" for v, d in zip(value, direct.holdout_rms, strict=True))
            + " |")
    lines += ["", "Masses [kg], consistent / Gaz p̂: " + ", ".join(
        f"{standard.values[i]:.3f} / {prior[i]:.3f}"
        for i in StandardLayout.from_names(standard.names).inertial[:, 0])]
    return "\n".join(lines) + "\n"


def _panda_prior_holdout(analysis: Analysis, limb: LimbAnalysis, prior: FloatArray
                         ) -> FloatArray:
    """Held-out torque RMS error of the prior θ₀ itself, on the held-out samples the methods
    are validated on."""
    from legid.sample_selection import usable_samples

    signals = analysis.whole("the prior's held-out torques").signals
    dynamics = limb.dynamics
    mask = usable_samples(signals, dynamics.columns, limb=dynamics.limb.name,
                          options=analysis.options, rate_hz=analysis.setup.rate_hz)
    mask[: analysis.n_identification] = False  # (N, n): each joint's own rows
    predicted = dynamics.predict_standard(signals, prior)
    error = np.where(mask, signals.tau[:, dynamics.columns] - predicted, 0.0)
    return np.asarray(np.sqrt(np.sum(error**2, axis=0) / np.maximum(mask.sum(axis=0), 1)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_consistent")
    parser.add_argument("--quick", action="store_true", help="3 seeds instead of 20")
    parser.add_argument("--seeds", type=int, default=None, help="number of seeds")
    args = parser.parse_args(argv)
    seeds = list(range(1, 1 + (args.seeds or (3 if args.quick else 20))))
    start = time.perf_counter()
    sections = ["# Physically consistent parameters (`consistent`, issue 16)", ""]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        log("ideal ...")
        sections.append(ideal_section())
        log("panda ...")
        sections.append(panda_section(folder))
        log("realistic ...")
        sections.append(realistic_section(folder, seeds))
    sections.append(f"_(total {time.perf_counter() - start:.0f} s)_")
    print("\n".join(sections))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
