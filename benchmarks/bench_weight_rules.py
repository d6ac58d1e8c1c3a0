"""Candidate weight rules of ``consistent`` side by side on the same rows (issue 16).

For every realistic paper16 hang log of ``bench_consistent`` (4 s and 20 s, S seeds, limb LF,
the log's URDF and the CAD-like prior 20–25 % off as priors) the analysis runs once through
``legid.analyze``; its weight search is intercepted to keep the convex program (the reduced data
term ‖Rθ − c‖², the prior), direct's standard errors and the least-regularized fit θ(λ_min).
Each rule below then picks its λ by the search of ``choose_weight`` (from 1e4 × rows down by
decades, then 6 bisections in log λ; every θ(λ) a warm-started Newton solve), and θ(λ) is scored
like ``bench_consistent``: held-out torque RMS error per joint / direct's (on the analysis's
held-out rows), base-parameter and standard-parameter relative errors against the truth, worst
mass ratio. The rule ``total`` is the released one (``legid.identification.consistent``); its λ
is checked against the pipeline's.

Rules (κ, n, G = AᵀA of the weighted rows as in ``choose_weight``; every rule keeps the total
bound ΔD ≤ n·κ and adds per-joint bounds; G_s = joint s's part of G, errors-in-variables
corrected, h_s = tr(G⁻¹G_s), Σ h_s = n; d = K(θ − θ_ref)):

- ``rise``: joint s's data-term rise ΔD_s = dᵀG_s d + 2dᵀ(G_s x_ref − g_s) ≤ κ h_s.
- ``rise+1sd``: ΔD_s ≤ κ (h_s + sd_s), sd_s that of the truth's ΔD_s for iid errors.
- ``cond+1sd``: ΔD_s ≤ κ h_s + sd of ΔD_s for d ~ N(0, κG⁻¹) given this log's per-joint
  gradients (grows with a joint's systematic misfit, i.e. with the log's length).
- ``rows c``: ΔD_s ≤ κ h_s + c·N_s (N_s joint s's rows).
- ``dist``, ``dist+1sd``: the shift of joint s's predicted torques, dᵀG_s d ≤ κ (h_s [+ sd_s]).
- ``window``, ``window+1sd``: the same on every third of the identification rows (sliding over
  the accumulator's batches: the held-out part is a third as long as the identification part).

``--quick``: 3 seeds instead of 20 (``--seeds N``: N). Run with ``OPENBLAS_NUM_THREADS=1``;
results in ``docs/results.md`` §6.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import legid
import legid.identification.consistent as consistent_module
from benchmarks.bench_consistent import (
    REALISTIC_IMU_BIAS,
    cad_prior,
    prior_urdf,
    relative,
    standard_of,
    true_standard,
)
from legid.identification.consistent_problem import ConvexProgram, StandardLayout
from legid.identification.direct import weighted_rows
from legid.options import AnalysisOptions
from legid.sample_selection import usable_samples
from recorder.scenarios import ScenarioConfig, record

FloatArray = NDArray[np.float64]
Ratio = Callable[[FloatArray], float]


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


@dataclasses.dataclass
class Captured:
    """What the weight rule sees, and the per-joint, per-batch systems beside it."""

    program: ConvexProgram
    K: FloatArray
    sigma: FloatArray
    gram: FloatArray
    n_rows: int
    theta_ref: FloatArray
    weight: float = 0.0
    batch_grams: FloatArray | None = None   # (B, n, n_b, n_b)
    batch_moments: FloatArray | None = None  # (B, n, n_b)
    joint_rows: FloatArray | None = None
    weights: FloatArray | None = None        # (n,) the rows' per-joint weights 1/σ_s


def capture(path: Path, options: AnalysisOptions) -> tuple[Any, Captured]:
    """The analysis with direct and consistent, and what its weight search saw."""
    seen: dict[str, Any] = {}
    choose, solve = consistent_module.choose_weight, consistent_module.solve_consistent

    def choose_spy(program: ConvexProgram, K: FloatArray, sigma: FloatArray, gram: FloatArray,
                   n_rows: int, theta_ref: FloatArray) -> Any:
        choice, theta = choose(program, K, sigma, gram, n_rows, theta_ref)
        seen["captured"] = Captured(program, K, sigma, gram, n_rows, theta_ref, choice.weight)
        return choice, theta

    def solve_spy(acc: Any, base: Any, prior: Any, **kwargs: Any) -> Any:
        if kwargs.get("weight") is None:
            rows = weighted_rows(acc, errors_in_variables=kwargs.get("errors_in_variables", True))
            factors = acc.batch_factors()
            w2 = rows.weights**2
            p = factors.shape[-1] - 1
            full = np.einsum("s,bsij,bsik->bsjk", w2, factors, factors)
            grams = full[:, :, :p, :p]
            if acc.has_errors and kwargs.get("errors_in_variables", True):
                grams = grams - w2[None, :, None, None] * acc.batch_error_grams()
            seen["batches"] = (grams, full[:, :, :p, p], acc.joint_rows.astype(float),
                               rows.weights)
        return solve(acc, base, prior, **kwargs)

    consistent_module.choose_weight, consistent_module.solve_consistent = choose_spy, solve_spy
    try:
        analysis = legid.analyze(path, options)
    finally:
        consistent_module.choose_weight, consistent_module.solve_consistent = choose, solve
    captured = seen["captured"]
    (captured.batch_grams, captured.batch_moments, captured.joint_rows,
     captured.weights) = seen["batches"]
    return analysis, captured


def _inv_sqrt(G: FloatArray) -> FloatArray:
    w, V = np.linalg.eigh((G + G.T) / 2)
    return np.asarray((V / np.sqrt(w)) @ V.T)


def _sqrt(H: FloatArray) -> FloatArray:
    w, V = np.linalg.eigh((H + H.T) / 2)
    return np.asarray((V * np.sqrt(np.clip(w, 0.0, None))) @ V.T)


def rise_null_sd(H: FloatArray) -> FloatArray:
    """(n,) sd of each joint's rise D_s(x*) − D_s(x̂) for iid unit errors, H (n, m, m) the
    whitened joint shares G^-½ G_s G^-½: rise_s = 2 v_sᵀu − uᵀH_s u, v_s ~ N(0, H_s)
    independent, u = Σ v_t; a quadratic form zᵀM_s z in the stacked white noise z."""
    n, m = H.shape[0], H.shape[1]
    roots = [_sqrt(h) for h in H]
    B = np.hstack(roots)
    out = np.empty(n)
    for s in range(n):
        S = np.zeros((m, n * m))
        S[:, s * m:(s + 1) * m] = roots[s]
        M = S.T @ B + B.T @ S - B.T @ H[s] @ B
        out[s] = np.sqrt(2.0 * np.sum(M * M))
    return out


def rules(c: Captured) -> dict[str, Ratio]:
    """Every candidate rule as θ ↦ the largest ratio of a quantity to its bound (≤ 1 passes)."""
    u = np.flatnonzero(np.isfinite(c.sigma) & (c.sigma > 0))
    assert c.batch_grams is not None and c.batch_moments is not None and c.joint_rows is not None
    tau = consistent_module.shift_threshold(c.gram[np.ix_(u, u)], c.sigma[u])
    kappa = tau / u.size
    G = c.gram[np.ix_(u, u)]
    Gs_full, gs_full = c.batch_grams.sum(axis=0), c.batch_moments.sum(axis=0)
    Gs = Gs_full[:, u][:, :, u]
    root = _inv_sqrt(G)
    H = np.einsum("ij,sjk,kl->sil", root, Gs, root)
    share = np.einsum("sii->s", H)
    share_sd = np.sqrt(2.0 * np.einsum("sij,sji->s", H, H))
    rise_sd = rise_null_sd(H)
    x_ref = c.K @ c.theta_ref
    gradient = (np.einsum("sij,j->si", Gs_full, x_ref) - gs_full)[:, u]
    cond_sd = np.sqrt(kappa**2 * share_sd**2
                      + 4 * kappa * np.einsum("si,ij,sj->s", gradient, np.linalg.inv(G), gradient))
    batches = c.batch_grams[:, :, u][:, :, :, u]
    length = max(1, round(batches.shape[0] / 3))
    windows = np.array([batches[i:i + length].sum(axis=0)
                        for i in range(batches.shape[0] - length + 1)])
    Hw = np.einsum("ij,wsjk,kl->wsil", root, windows, root)
    w_share = np.einsum("wsii->ws", Hw)
    w_sd = np.sqrt(2.0 * np.einsum("wsij,wsji->ws", Hw, Hw))
    floor = float(np.sum((c.program.R @ c.theta_ref - c.program.c) ** 2))

    def total(theta: FloatArray) -> float:
        return (float(np.sum((c.program.R @ theta - c.program.c) ** 2)) - floor) / tau

    def rise(theta: FloatArray) -> FloatArray:
        d = c.K @ theta - x_ref
        return np.asarray(np.einsum("i,sij,j->s", d, Gs_full, d)
                          + 2.0 * (np.einsum("i,sij,j->s", d, Gs_full, x_ref) - gs_full @ d))

    def dist(theta: FloatArray) -> FloatArray:
        d = (c.K @ theta - x_ref)[u]
        return np.asarray(np.einsum("i,sij,j->s", d, Gs, d))

    def window(theta: FloatArray) -> FloatArray:
        d = (c.K @ theta - x_ref)[u]
        return np.asarray(np.einsum("i,wsij,j->ws", d, windows, d))

    def with_joints(quantity: Callable[[FloatArray], FloatArray], bound: FloatArray) -> Ratio:
        return lambda theta: max(total(theta), float(np.max(quantity(theta) / bound)))

    return {
        "total (released)": total,
        "rise": with_joints(rise, kappa * share),
        "rise+1sd": with_joints(rise, kappa * (share + rise_sd)),
        "cond+1sd": with_joints(rise, kappa * share + cond_sd),
        "rows 0.005": with_joints(rise, kappa * share + 0.005 * c.joint_rows),
        "rows 0.01": with_joints(rise, kappa * share + 0.01 * c.joint_rows),
        "dist": with_joints(dist, kappa * share),
        "dist+1sd": with_joints(dist, kappa * (share + share_sd)),
        "window": with_joints(window, kappa * w_share),
        "window+1sd": with_joints(window, kappa * (w_share + w_sd)),
    }


def search(c: Captured, ratio: Ratio) -> tuple[float, FloatArray]:
    """The largest λ with ratio(θ(λ)) ≤ 1, by ``choose_weight``'s search."""
    low, high = (r * max(c.n_rows, 1) for r in consistent_module.WEIGHT_RANGE)
    program = c.program
    best: tuple[float, FloatArray] = (low, c.theta_ref)
    failed: tuple[float, FloatArray] | None = None
    weight, theta = high, program.newton(program.prior, high)
    while weight > low * 1.0001:
        if ratio(theta) <= 1.0:
            best = (weight, theta)
            break
        failed = (weight, theta)
        weight /= 10.0
        theta = program.newton(theta, weight)
    for _ in range(6 if failed is not None and best[0] > low else 0):
        assert failed is not None
        middle = float(np.sqrt(best[0] * failed[0]))
        theta = program.newton(best[1], middle)
        if ratio(theta) <= 1.0:
            best = (middle, theta)
        else:
            failed = (middle, theta)
    return best[0], program.newton(best[1], best[0])


@dataclasses.dataclass
class Score:
    holdout: FloatArray
    base: FloatArray
    standard: FloatArray
    mass: float
    weight: float
    extrapolation: FloatArray | None = None


def extrapolation(c: Captured, theta: FloatArray, W: FloatArray, mask: NDArray[np.bool_]
                  ) -> FloatArray:
    """(n,) per joint, the mean-square shift θ(λ) − θ_ref of the predicted torques on the
    held-out rows over the same on the identification rows (weighted, per row): > 1 when the
    prior moves what the held-out part excites more than the identification part does."""
    assert c.batch_grams is not None and c.joint_rows is not None and c.weights is not None
    d = c.K @ (theta - c.theta_ref)
    identification = np.einsum("i,sij,j->s", d, c.batch_grams.sum(axis=0), d) / c.joint_rows
    shift = np.where(mask, np.einsum("tjp,p->tj", W, theta - c.theta_ref), 0.0)
    held = c.weights**2 * np.sum(shift**2, axis=0) / mask.sum(axis=0)
    return np.asarray(held / identification)


def scorer(analysis: Any) -> Callable[[FloatArray, float, Captured | None], Score]:
    """Scores θ on the analysis's held-out rows and against the log's truth."""
    limb = analysis.limbs["LF"]
    dynamics, standard = limb.dynamics, standard_of(limb)
    signals = analysis.whole("the candidate rules' held-out torques").signals
    mask = usable_samples(signals, dynamics.columns, limb=dynamics.limb.name,
                          options=analysis.options, rate_hz=analysis.setup.rate_hz)
    mask[: analysis.n_identification] = False
    keep = np.flatnonzero(mask.any(axis=1))
    W = dynamics.standard_rows(signals, keep)
    tau, mask = signals.tau[keep][:, dynamics.columns], mask[keep]
    direct = limb.methods["direct"].holdout_rms
    truth = true_standard(analysis, standard.names)
    layout = StandardLayout.from_names(standard.names)
    inertial, masses = layout.inertial.reshape(-1), layout.inertial[:, 0]

    def score(theta: FloatArray, weight: float, c: Captured | None) -> Score:
        """θ's scores; with ``c`` (the rule's inputs) also its extrapolation factors."""
        assert c is not None
        error = np.where(mask, tau - np.einsum("tjp,p->tj", W, theta), 0.0)
        holdout = np.sqrt(np.sum(error**2, axis=0) / mask.sum(axis=0)) / direct
        ratio = theta[masses] / truth[masses]
        return Score(holdout, relative(c.K @ theta, limb.true_values),
                     relative(theta[inertial], truth[inertial]),
                     float(np.max(np.maximum(ratio, 1 / ratio))), weight,
                     extrapolation(c, theta, W, mask))

    return score


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_weight_rules")
    parser.add_argument("--quick", action="store_true", help="3 seeds instead of 20")
    parser.add_argument("--seeds", type=int, default=None, help="number of seeds")
    args = parser.parse_args(argv)
    args.seeds = args.seeds or (3 if args.quick else 20)
    start = time.perf_counter()
    scores: dict[tuple[float, str, str], list[Score]] = {}
    checks: list[float] = []
    options = AnalysisOptions(limbs=("LF",), imu_bias_std=REALISTIC_IMU_BIAS,
                              methods=("direct", "consistent"))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for duration in (4.0, 20.0):
            for seed in range(1, args.seeds + 1):
                path = folder / f"realistic_{duration:g}s_{seed}.mcap"
                record(ScenarioConfig(scenario="hang", profile="realistic", seed=seed,
                                      duration_s=duration), path)
                analysis, captured = capture(path, options)
                names = standard_of(analysis.limbs["LF"]).names
                cad = prior_urdf(analysis.model.urdf, names,
                                 cad_prior(true_standard(analysis, names), names, seed),
                                 folder / f"cad_{seed}.urdf")
                for label in ("URDF", "CAD ±20–25 %"):
                    if label != "URDF":
                        analysis, captured = capture(
                            path, dataclasses.replace(options, prior_urdf=str(cad)))
                    score = scorer(analysis)
                    for name, ratio in rules(captured).items():
                        weight, theta = search(captured, ratio)
                        if name.startswith("total"):
                            checks.append(weight / captured.weight)
                        scores.setdefault((duration, label, name), []).append(
                            score(theta, weight, captured))
                path.unlink()
                log(f"  {duration:g} s seed {seed}: {time.perf_counter() - start:.0f} s")
    lines = [f"# Candidate weight rules, limb LF, {args.seeds} seeds", "",
             f"λ of `total` / the pipeline's: {min(checks):.6f} … {max(checks):.6f}.", "",
             "| log | prior | rule | held-out worst (per joint) | base p90 | standard p90 | "
             "mass worst | λ median |", "|---|---|---|---|---|---|---|---|"]
    for (duration, label, name), pool in scores.items():
        held = np.array([s.holdout for s in pool])
        base = np.concatenate([s.base for s in pool])
        standard = np.concatenate([s.standard for s in pool])
        lines.append(
            f"| {duration:g} s | {label} | {name} | {held.max():.3f} "
            f"({' '.join(f'{v:.3f}' for v in held.max(axis=0))}) | "
            f"{np.percentile(base, 90):.1%} | {np.percentile(standard, 90):.1%} | "
            f"{max(s.mass for s in pool):.2f} | {np.median([s.weight for s in pool]):.3g} |")
    lines += ["", "Extrapolation factor of the released rule's θ (held-out / identification "
              "mean-square shift of the predicted torques from θ_ref, per row), median and worst "
              "over seeds, per joint:", "", "| log | prior | median | worst |", "|---|---|---|---|"]
    for (duration, label, name), pool in scores.items():
        if name.startswith("total"):
            factors = np.array([s.extrapolation for s in pool])
            lines.append(f"| {duration:g} s | {label} | "
                         f"{' '.join(f'{v:.2f}' for v in np.median(factors, axis=0))} | "
                         f"{' '.join(f'{v:.1f}' for v in factors.max(axis=0))} |")
    lines.append(f"\n_(total {time.perf_counter() - start:.0f} s)_")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
