"""The ``consistent`` method against ``direct`` and the truth (issue 16).

Measured in one run (recordings made here with ``recorder.scenarios.record`` in a temporary
folder, except the shipped ideal log), limb LF of paper16 unless said otherwise:

1. *ideal*: the shipped ``recordings/paper16_hang.mcap``, every limb, the URDF (= truth) as
   prior: worst |error| / max(1 %·|true|, 1e-3) over the base parameters, beside direct's.
2. *realistic hang*, 4 s and 20 s logs, S seeds (sensor noise differs, the Table II motion does
   not), IMU-bias term as in ``bench_accuracy``; priors: the URDF (= truth) and a CAD-like prior
   (every body's mass and inertia about its CoM scaled by 1 ± U(0.20, 0.25), signs and sizes
   seeded by the recording's seed). Consistency of every body; base-parameter relative error
   (median, p90 over seeds × parameters) of direct and consistent; held-out torque RMS error
   ratio consistent / direct per joint; the standard parameters (all 40 inertial ones, including
   those no base parameter contains) against the truth, beside the prior's; the worst mass ratio;
   the coverage of the reported standard errors; the solve time per limb (weight search,
   jackknife and all, after one warm-up solve that compiles the cvxpy problem).
3. *Panda (real data)*, ``../shared/external/panda-gaz2019``: the log written with the log
   contract (no IMU: fixed base), a URDF from the Panda's modified DH table with Gaz et al.'s
   feasible parameters p̂ (supplementary Tables VIII–IX) as inertials and prior; friction
   fv, fc, fo. Held-out torque error of direct, consistent and the prior itself.

``--quick``: 3 seeds instead of 20 (``--seeds N``: N). Run with ``OPENBLAS_NUM_THREADS=1``.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from benchmarks.limb_capture import LimbRun, analyze_limbs
from legid.identification.consistent import ConsistentResult, solve_consistent
from legid.identification.consistent_problem import StandardLayout
from legid.identification.pseudo_inertia import inertia_tensor
from legid.options import AnalysisOptions
from legid.regressors import FrictionModel
from recorder.scenarios import ScenarioConfig, record
from recorder.sensors import PROFILES

FloatArray = NDArray[np.float64]
ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "recordings" / "paper16_hang.mcap"
PANDA = ROOT.parent / "shared" / "external" / "panda-gaz2019"
REALISTIC_IMU_BIAS = (PROFILES["realistic"].gyro_bias, PROFILES["realistic"].accel_bias)
ABS_FLOOR = 1e-3


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def relative(estimate: FloatArray, true: FloatArray) -> FloatArray:
    return np.asarray(np.abs(estimate - true) / np.maximum(np.abs(true), ABS_FLOOR))


def cad_prior(truth: FloatArray, names: tuple[str, ...], seed: int) -> FloatArray:
    """Every body's mass and inertia about its CoM scaled by 1 ± U(0.20, 0.25) (seeded)."""
    rng = np.random.default_rng(1000 + seed)
    prior = truth.copy()
    for index in StandardLayout.from_names(names).inertial:
        phi = prior[index]
        m, c = phi[0], phi[1:4] / phi[0]
        shift = float(c @ c) * np.eye(3) - np.outer(c, c)
        inertia_c = inertia_tensor(phi) - m * shift
        a, b = rng.choice([-1.0, 1.0], 2) * rng.uniform(0.20, 0.25, 2)
        m2 = m * (1 + a)
        inertia = inertia_c * (1 + b) + m2 * shift
        prior[index] = [m2, *(m2 * c), inertia[0, 0], inertia[0, 1], inertia[1, 1],
                        inertia[0, 2], inertia[1, 2], inertia[2, 2]]
    return prior


def timed_solve(run: LimbRun, prior: FloatArray) -> tuple[ConsistentResult, float]:
    start = time.perf_counter()
    result = solve_consistent(run.accumulator, run.base, prior, reference=run.direct)
    return result, time.perf_counter() - start


# --------------------------------------------------------------------- 1. ideal
def ideal_section() -> str:
    _, runs = analyze_limbs(SHIPPED, AnalysisOptions())
    lines = ["## 1. Ideal shipped log, every limb, URDF prior", "",
             "Worst |error| / max(1 %·|true|, 1e-3) over the limb's base parameters (target: "
             "≤ 1 for every parameter, as direct).", "",
             "| limb | direct | consistent | bodies consistent | weight λ | solve [s] |",
             "|---|---|---|---|---|---|"]
    for name, run in runs.items():
        assert run.truth is not None
        true = run.base.values(run.truth)
        tol = np.maximum(0.01 * np.abs(true), 1e-3)
        result, seconds = timed_solve(run, run.regressor.true_parameters())
        lines.append(
            f"| {name} | {np.max(np.abs(run.direct.estimates - true) / tol):.3g} | "
            f"{np.max(np.abs(result.result.estimates - true) / tol):.3g} | "
            f"{sum(b.consistent for b in result.bodies)}/{len(result.bodies)} | "
            f"{result.weight.weight:.3g} | {seconds:.2f} |")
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


def add_run(pool: Pool, run: LimbRun, prior: FloatArray) -> None:
    assert run.truth is not None and run.direct_holdout is not None
    result, seconds = timed_solve(run, prior)
    true = run.base.values(run.truth)
    layout = StandardLayout.from_names(run.base.standard_names)
    inertial = layout.inertial.reshape(-1)
    pool.runs += 1
    pool.consistent_runs += int(result.consistent)
    pool.margins.append(min(b.triangle_margin for b in result.bodies))
    pool.direct_rel.append(relative(run.direct.estimates, true))
    pool.rel.append(relative(result.result.estimates, true))
    pool.holdout_ratio.append(run.holdout_rms(result.result.estimates) / run.direct_holdout)
    pool.standard_rel.append(relative(result.standard[inertial], run.truth[inertial]))
    pool.prior_rel.append(relative(prior[inertial], run.truth[inertial]))
    masses = result.standard[layout.inertial[:, 0]] / run.truth[layout.inertial[:, 0]]
    pool.mass_ratio.append(float(np.max(np.maximum(masses, 1 / masses))))
    pool.covered.append(float(np.mean(np.abs(result.result.estimates - true)
                                      <= 3 * result.result.std_errors)))
    pool.direct_covered.append(float(np.mean(np.abs(run.direct.estimates - true)
                                             <= 3 * run.direct.std_errors)))
    pool.seconds.append(seconds)
    pool.weights.append(result.weight.weight)


def realistic_section(folder: Path, seeds: list[int]) -> str:
    pools: dict[tuple[float, str], Pool] = {}
    joints: tuple[str, ...] = ()
    for duration in (4.0, 20.0):
        for seed in seeds:
            path = folder / f"realistic_{duration:g}s_{seed}.mcap"
            start = time.perf_counter()
            record(ScenarioConfig(scenario="hang", profile="realistic", seed=seed,
                                  duration_s=duration), path)
            _, runs = analyze_limbs(path, AnalysisOptions(limbs=("LF",),
                                                          imu_bias_std=REALISTIC_IMU_BIAS))
            run = runs["LF"]
            joints = run.identifier.limb.joints
            assert run.truth is not None
            for label, prior in (("URDF", run.regressor.true_parameters()),
                                 ("CAD ±20–25 %", cad_prior(run.truth, run.base.standard_names,
                                                            seed))):
                add_run(pools.setdefault((duration, label), Pool()), run, prior)
            path.unlink()
            log(f"  {duration:g} s seed {seed}: {time.perf_counter() - start:.1f} s")
    lines = [
        f"## 2. Realistic hang, limb LF, {len(seeds)} seeds", "",
        "*rel. error*: |error| / max(|true|, 1e-3), median / p90 over seeds × base parameters. "
        "*held-out*: consistent / direct held-out torque RMS error per joint, median and worst "
        "over seeds × joints (target ≤ 1.1). *standard*: the 40 inertial standard parameters "
        "against the truth (median / p90 relative error), beside the prior's own error. "
        "*mass ratio*: worst over seeds × bodies of max(m/m_true, m_true/m) (target < 1.5). "
        "*coverage*: truth within 3 reported standard errors.", "",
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
PANDA_DH = ((0.0, 0.333, 0.0), (0.0, 0.0, -np.pi / 2), (0.0, 0.316, np.pi / 2),
            (0.0825, 0.0, np.pi / 2), (-0.0825, 0.384, -np.pi / 2), (0.0, 0.0, np.pi / 2),
            (0.088, 0.0, np.pi / 2))
#: c1z does not enter the dynamics ("*" in Table VIII); any value will do.
PANDA_C1Z = -0.1


def gaz_feasible() -> dict[str, float]:
    """p̂ of Tables VIII–IX of Gaz et al.'s supplementary material (name -> value)."""
    key = re.compile(r"^(m[1-7]|c[1-7][xyz]|I[1-7](xx|xy|xz|yy|yz|zz))$")
    values: dict[str, float] = {}
    text = (PANDA / "supplementary.txt").read_text(encoding="utf-8")
    for line in text[text.index("TABLE VIII"):].splitlines():
        parts = line.split()
        if len(parts) >= 5 and key.match(parts[0]) and parts[0] not in values:
            values[parts[0]] = PANDA_C1Z if parts[3] == "*" else float(parts[3])
    if len(values) != 7 * 10:
        raise SystemExit(f"expected 70 feasible parameters in supplementary.txt, found "
                         f"{len(values)}")
    return values


def panda_urdf() -> str:
    p = gaz_feasible()
    out = ['<?xml version="1.0"?>', '<robot name="panda_gaz2019">',
           '  <link name="panda_link0"/>']
    for i, (a, d, alpha) in enumerate(PANDA_DH, start=1):
        xyz = (float(a), float(-np.sin(alpha) * d), float(np.cos(alpha) * d))
        out.append(f'  <joint name="panda_joint{i}" type="revolute">'
                   f'<parent link="panda_link{i - 1}"/><child link="panda_link{i}"/>'
                   f'<origin xyz="{xyz[0]!r} {xyz[1]!r} {xyz[2]!r}" rpy="{float(alpha)!r} 0 0"/>'
                   '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="87" velocity="3"/>'
                   '</joint>')
        out.append(
            f'  <link name="panda_link{i}"><inertial>'
            f'<origin xyz="{p[f"c{i}x"]} {p[f"c{i}y"]} {p[f"c{i}z"]}" rpy="0 0 0"/>'
            f'<mass value="{p[f"m{i}"]}"/>'
            f'<inertia ixx="{p[f"I{i}xx"]}" ixy="{p[f"I{i}xy"]}" ixz="{p[f"I{i}xz"]}" '
            f'iyy="{p[f"I{i}yy"]}" iyz="{p[f"I{i}yz"]}" izz="{p[f"I{i}zz"]}"/>'
            '</inertial></link>')
    out.append("</robot>")
    return "\n".join(out) + "\n"


def panda_log(folder: Path) -> Path:
    from legid.recording import JointSamples
    from recorder.mcap_writer import write_mcap

    def column(name: str, n: int) -> FloatArray:
        values = np.loadtxt(PANDA / f"exciting_traj_{name}.txt")
        return np.asarray(values.reshape(-1, n), dtype=np.float64)

    t_s = np.loadtxt(PANDA / "exciting_traj_time.txt")
    names = tuple(f"panda_joint{i}" for i in range(1, 8))
    joints = JointSamples(
        t_ns=np.round(t_s * 1e9).astype(np.int64), names=names,
        position=column("positions", 7), velocity=column("velocity", 7),
        effort=column("torques", 7),
    )
    path = folder / "panda_gaz2019.mcap"
    write_mcap(path, joints=joints, imu=None, urdf=panda_urdf(), metadata={})
    return path


def panda_section(folder: Path) -> str:
    if not PANDA.exists():
        return "## 3. Panda\n\nskipped: ../shared/external/panda-gaz2019 is absent\n"
    path = panda_log(folder)
    # Seven joints rarely all move at once: every sample is used (min_speed=0).
    options = AnalysisOptions(friction=FrictionModel(viscous=True, coulomb=True, offset=True),
                              min_speed=0.0)
    _, runs = analyze_limbs(path, options)
    (name, run), = runs.items()
    prior = run.regressor.true_parameters()  # the URDF's: Gaz's p̂
    result, seconds = timed_solve(run, prior)
    assert run.direct_holdout is not None and run.torque_rms is not None
    held = {"direct": run.direct_holdout,
            "consistent": run.holdout_rms(result.result.estimates),
            "prior (Gaz p̂, our friction 0)": run.holdout_rms(run.base.values(prior))}
    joints = run.identifier.limb.joints
    lines = [
        "## 3. Panda, real data (Gaz et al. 2019)", "",
        f"Limb {name}: {run.accumulator.n_samples} identification samples, "
        f"{run.base.rank} base parameters; consistent: "
        f"{sum(b.consistent for b in result.bodies)}/{len(result.bodies)} bodies consistent, "
        f"λ = {result.weight.weight:.3g}, shift {result.weight.shift:.2f} σ, solve "
        f"{seconds:.2f} s. Held-out torque RMS error [N·m] (last 25 % of the run) and "
        "ratio to direct's:", "",
        "| estimate | " + " | ".join(joints) + " |", "|---|" + "---|" * len(joints),
        "| torque RMS | " + " | ".join(f"{v:.3g}" for v in run.torque_rms) + " |",
    ]
    for label, value in held.items():
        lines.append(f"| {label} | " + " | ".join(
            f"{v:.3g} ({v / d:.2f}×)" for v, d in zip(value, run.direct_holdout, strict=True))
            + " |")
    lines += ["", "Masses [kg], consistent / Gaz p̂: " + ", ".join(
        f"{result.standard[i]:.3f} / {prior[i]:.3f}"
        for i in StandardLayout.from_names(run.base.standard_names).inertial[:, 0])]
    return "\n".join(lines) + "\n"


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
