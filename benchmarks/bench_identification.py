"""Identification methods: calibration of the standard errors, accuracy, streaming cost.

Uses the reference leg of ``tests/test_identification.py`` (4-joint x-y-y-y leg hung from a
fixed body, pinocchio RNEA + friction torques, 32 base parameters as in Table I, 8 s at 1 kHz)
and measures side by side in one run:

- *calibration*: over S seeds of autocorrelated torque noise (white noise through a
  Savitzky–Golay filter, window 51 at 1 kHz, plus a component common to all joints), the share
  of estimates within 3 reported standard errors — jackknife (reported) vs iid (textbook) — and
  the standard deviation of the normalized errors (1 when calibrated), for direct and E-B;
- *accuracy*: RMS over seeds of the relative error of every base parameter, direct vs E-B;
- *streaming*: time and tracemalloc peak of accumulating and solving 1× and 10× as many rows in
  1000-row chunks (the rows are the leg's, tiled with fresh white noise).

``--quick``: 6 seeds and 1× = 8,000 / 10× = 80,000 rows instead of 20 seeds and 60,000 / 600,000.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np
import pinocchio as pin
from scipy.signal import savgol_filter

from legid.identification import LimbAccumulator, MethodResult, solve_direct, solve_eb
from tests import test_identification as ref

CHUNK = 1000


def _noise(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    common = rng.standard_normal((shape[0], 1))
    return 0.5 * savgol_filter(rng.standard_normal(shape) + 0.5 * common, 51, 3, axis=0)


def _accumulate(W_b: np.ndarray, Y: np.ndarray) -> LimbAccumulator:
    acc = LimbAccumulator(W_b.shape[1], W_b.shape[2])
    for lo in range(0, W_b.shape[0], CHUNK):
        acc.add(W_b[lo : lo + CHUNK], Y[lo : lo + CHUNK])
    return acc


def _calibration(leg: ref.Leg, seeds: int) -> str:
    results: dict[str, list[MethodResult]] = {"direct": [], "eb": []}
    for seed in range(seeds):
        acc = _accumulate(leg.W_b, leg.tau + _noise(np.random.default_rng(seed), leg.tau.shape))
        results["direct"].append(solve_direct(acc, leg.names))
        results["eb"].append(solve_eb(acc, leg.names, leg.link))
    lines = [
        "| method | within 3σ (jackknife) | within 3σ (iid) | std of z (jackknife) | "
        "std of z (iid) | RMS relative error | batches × rows |",
        "|---|---|---|---|---|---|---|",
    ]
    for method, rs in results.items():
        err = np.array([r.estimates - leg.delta_b for r in rs])
        z = err / np.array([r.std_errors for r in rs])
        zi = err / np.array([r.iid_std_errors for r in rs])
        scale = np.maximum(np.abs(leg.delta_b), 1e-3)
        rel = float(np.sqrt(np.mean((err / scale) ** 2)))
        lines.append(
            f"| {method} | {np.mean(np.abs(z) <= 3):.1%} | {np.mean(np.abs(zi) <= 3):.1%} | "
            f"{z.std():.2f} | {zi.std():.2f} | {rel:.2e} | {rs[0].n_batches} × "
            f"{rs[0].batch_rows} |"
        )
    ratio = np.median(
        [e.std_errors / d.std_errors for e, d in zip(results["eb"], results["direct"], strict=True)]
    )
    lines.append("")
    lines.append(
        f"Median over parameters and seeds of the E-B standard error over the direct one: "
        f"{ratio:.2f} (E-B uses only joint s's rows for link s; direct uses every row)."
    )
    conds = results["eb"][0].condition_numbers
    lines.append("")
    lines.append(
        f"Condition numbers (unweighted, unscaled, as the paper): direct "
        f"{results['direct'][0].condition_numbers[0]:.0f}; E-B links 1..4 "
        + ", ".join(f"{c:.0f}" for c in conds)
        + " (paper: 72; 32, 38, 50, 24)."
    )
    return (
        f"### Calibration over {seeds} seeds ({seeds} × {leg.delta_b.size} estimates per method)"
        "\n\n" + "\n".join(lines)
    )


def _streaming(leg: ref.Leg, rows_1x: int) -> str:
    rng = np.random.default_rng(0)
    n_leg = leg.W_b.shape[0]
    lines = [
        "| rows per joint | accumulate [s] | direct + E-B solve [s] | peak traced memory [MB] |",
        "|---|---|---|---|",
    ]
    times = []
    for rows in (rows_1x, 10 * rows_1x):
        tracemalloc.start()
        start = time.perf_counter()
        acc = LimbAccumulator(leg.W_b.shape[1], leg.W_b.shape[2])
        for lo in range(0, rows, CHUNK):
            idx = np.arange(lo, min(lo + CHUNK, rows)) % n_leg  # the leg's rows, tiled
            acc.add(leg.W_b[idx], leg.tau[idx] + 0.05 * rng.standard_normal((idx.size, 4)))
        mid = time.perf_counter()
        solve_direct(acc, leg.names)
        solve_eb(acc, leg.names, leg.link)
        end = time.perf_counter()
        peak = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
        times.append(end - start)
        lines.append(f"| {rows:,} | {mid - start:.2f} | {end - mid:.2f} | {peak:.1f} |")
    lines.append("")
    lines.append(
        f"Time ratio 10× / 1× (accumulate + solve): {times[1] / times[0]:.1f} (linear growth "
        "is 10; the solves cost the same for any length). Peak traced memory includes each "
        "1000-row chunk being built."
    )
    return "### Streaming cost\n\n" + "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_identification")
    parser.add_argument("--quick", action="store_true", help="6 seeds, 8k/80k rows")
    args = parser.parse_args(argv)
    model = pin.buildModelFromXML(ref.URDF)
    q, v, a = ref._trajectory(np.random.default_rng(0))
    W, tau = ref._rows(model, q, v, a)
    independent, delta_b, link = ref._reduce(W, ref._standard_parameters(model))
    names = tuple(f"b{i + 1:02d}" for i in range(independent.size))
    leg = ref.Leg(W, tau, W[:, :, independent], delta_b, names, link)
    print("## Identification methods (bench_identification)\n")
    print(_calibration(leg, 6 if args.quick else 20))
    print()
    print(_streaming(leg, 8_000 if args.quick else 60_000))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
