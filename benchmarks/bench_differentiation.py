"""Differentiation accuracy (and the shared-gain Kalman speed-up), side by side in one run.

1. Cutoff-factor sweep on synthetic multisines (five 0.3 rad tones up to f_max, σ_q = 1e-4 rad,
   1 kHz, 8 s): q̈ relative RMS error for cutoff f_c = κ·f_max; this is what fixes
   each filter's ``cutoff_factor`` (``legid.signals.FILTER_TYPES``).
2. The automatic rule against fixed settings tuned for a 1 Hz signal, on the same multisines.
3. ``realistic`` recordings of ``hang`` and ``shake`` (``recorder.scenarios.simulate``): q̈ and ω̇
   RMS error against the simulator's truth, and against the truth passed through the same filter
   (what identification sees: parallel filtering applies the filter to τ too), for both filters
   and plain double differencing (``np.gradient`` twice).
4. Kalman/RTS: the shared-gain smoother against filterpy per channel (same result, time ratio).
5. Edge error: q̈ RMS error at a distance from the first sample, in cutoff periods, relative to
   the interior (20 noisy 6 Hz multisines), which fixes the default edge trims.

``python -m benchmarks.bench_differentiation [--quick]`` prints a Markdown section.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numpy.typing import NDArray

from legid.recording import Recording
from legid.signals import (
    FilterSettings,
    KalmanSettings,
    SavgolSettings,
    choose_settings,
    condition,
    differentiate,
    kalman,
    savgol,
    settings_for_bandwidth,
    smooth,
)

FloatArray = NDArray[np.float64]
RATE_HZ = 1000.0
SIGMA_Q = 1e-4
KAPPAS = (1.5, 2.0, 3.0, 4.0, 6.0, 8.0)


def multisine(n: int, f_max: float, seed: int) -> tuple[FloatArray, FloatArray]:
    t = np.arange(n) / RATE_HZ
    rng = np.random.default_rng(seed)
    freqs = np.linspace(f_max / 5, f_max, 5)
    arg = 2 * np.pi * freqs[None, :] * t[:, None] + rng.uniform(0, 2 * np.pi, 5)
    q = 0.3 * np.sin(arg).sum(1)
    ddq = -(0.3 * (2 * np.pi * freqs) ** 2 * np.sin(arg)).sum(1)
    return q + SIGMA_Q * rng.standard_normal(n), ddq


def rel_error(settings: FilterSettings, z: FloatArray, ddq: FloatArray) -> float:
    k = max(settings.trim_samples(RATE_HZ), 1)
    est = differentiate(z, RATE_HZ, settings).second
    return float(np.sqrt(np.mean((est - ddq)[k:-k] ** 2)) / np.sqrt(np.mean(ddq[k:-k] ** 2)))


def sweep(n: int, f_maxes: tuple[float, ...]) -> None:
    print("### 1. Cutoff factor κ = f_c / f_max (q̈ relative RMS error)\n")
    print("| filter | f_max [Hz] | " + " | ".join(f"κ = {k:g}" for k in KAPPAS) + " |")
    print("|---|---|" + "---|" * len(KAPPAS))
    for label, method, extra in (
        ("Savitzky–Golay, order 7", "savgol", {"polyorder": 7}),
        ("Savitzky–Golay, order 5", "savgol", {"polyorder": 5}),
        ("Kalman/RTS, constant acceleration", "kalman", {"model": "ca"}),
        ("Kalman/RTS, constant jerk", "kalman", {"model": "cj"}),
    ):
        for f_max in f_maxes:
            z, ddq = multisine(n, f_max, seed=int(10 * f_max))
            row = []
            for kappa in KAPPAS:
                s = settings_for_bandwidth(
                    f_max, RATE_HZ, kind=method, noise_std=SIGMA_Q, cutoff_factor=kappa,
                    **extra,  # type: ignore[arg-type]
                )
                row.append(rel_error(s, z, ddq))
            print(f"| {label} | {f_max:g} | " + " | ".join(f"{e:.1e}" for e in row) + " |")
    print()


def rule_vs_fixed(n: int, f_maxes: tuple[float, ...]) -> None:
    print("### 2. Automatic settings vs settings tuned for 1 Hz (q̈ relative RMS error)\n")
    fixed = {
        m: settings_for_bandwidth(1.0, RATE_HZ, kind=m, noise_std=SIGMA_Q)
        for m in ("savgol", "kalman")
    }
    print("| f_max [Hz] | estimated f_b [Hz] | SG auto | SG fixed | Kalman auto | Kalman fixed "
          "| double diff |")
    print("|---|---|---|---|---|---|---|")
    for f_max in f_maxes:
        z, ddq = multisine(n, f_max, seed=int(10 * f_max) + 1)
        auto = {m: choose_settings(z, RATE_HZ, kind=m) for m in ("savgol", "kalman")}
        dd = np.gradient(np.gradient(z, 1 / RATE_HZ), 1 / RATE_HZ)
        e_dd = np.sqrt(np.mean((dd - ddq)[10:-10] ** 2)) / np.sqrt(np.mean(ddq**2))
        cells = [rel_error(s, z, ddq) for s in
                 (auto["savgol"], fixed["savgol"], auto["kalman"], fixed["kalman"])]
        print(f"| {f_max:g} | {auto['savgol'].bandwidth_hz:.2f} | "
              + " | ".join(f"{e:.1e}" for e in cells) + f" | {e_dd:.1e} |")
    print()


def realistic(duration_s: float) -> None:
    from recorder.scenarios import ScenarioConfig, simulate

    print(f"### 3. `realistic` recordings ({duration_s:g} s, 16 joints, 1 kHz, seed 1)\n")
    print("RMS over all joints (q̈) or axes (ω̇), trimmed edges removed. *vs truth*: against "
          "the simulator's exact q̈ and ω̇; *vs filtered truth*: against the truth passed through "
          "the same filter.\n")
    print("| scenario | filter | cutoff joints / IMU [Hz] | q̈ vs truth [rad/s²] "
          "| q̈ vs filtered truth | ω̇ vs truth [rad/s²] | ω̇ vs filtered truth | RMS q̈ / ω̇ |")
    print("|---|---|---|---|---|---|---|---|")
    for scenario in ("hang", "shake"):
        r = simulate(ScenarioConfig(scenario=scenario, profile="realistic", seed=1,
                                    duration_s=duration_s))
        rec = Recording(joints=r.joints, imu=r.imu)
        rms = (np.sqrt(np.mean(r.ddq**2)), np.sqrt(np.mean(r.omega_dot**2)))
        for method in ("savgol", "kalman"):
            c = condition(rec, kind=method)
            rows = np.searchsorted(r.joints.t_ns, c.t_ns)
            assert c.omega_dot is not None and c.imu_settings is not None
            full = slice(rows[0], rows[-1] + 1)
            ddq_f = smooth(r.ddq, RATE_HZ, c.settings)[full]
            wd_f = smooth(r.omega_dot, RATE_HZ, c.imu_settings)[full]
            cells = (
                np.sqrt(np.mean((c.ddq - r.ddq[rows]) ** 2)),
                np.sqrt(np.mean((c.ddq - ddq_f) ** 2)),
                np.sqrt(np.mean((c.omega_dot - r.omega_dot[rows]) ** 2)),
                np.sqrt(np.mean((c.omega_dot - wd_f) ** 2)),
            )
            cut = f"{c.settings.cutoff_hz(RATE_HZ):.0f} / {c.imu_settings.cutoff_hz(RATE_HZ):.0f}"
            print(f"| {scenario} | {method} | {cut} | " + " | ".join(f"{x:.3g}" for x in cells)
                  + f" | {rms[0]:.2f} / {rms[1]:.2f} |")
        g = np.gradient
        dd = g(g(r.joints.position, 1 / RATE_HZ, axis=0), 1 / RATE_HZ, axis=0)
        wd = g(r.imu.angular_velocity, 1 / RATE_HZ, axis=0)
        inner = slice(10, -10)
        print(f"| {scenario} | double diff | – | "
              f"{np.sqrt(np.mean((dd - r.ddq)[inner] ** 2)):.3g} | – | "
              f"{np.sqrt(np.mean((wd - r.omega_dot)[inner] ** 2)):.3g} | – | "
              f"{rms[0]:.2f} / {rms[1]:.2f} |")
    print()


def speed(n: int, channels: int) -> None:
    print(f"### 4. Kalman/RTS shared gain vs filterpy ({channels} channels × {n} samples, "
          "constant jerk)\n")
    rng = np.random.default_rng(7)
    z = np.cumsum(rng.standard_normal((n, channels)), axis=0) * 1e-3
    q = kalman.process_noise_for_cutoff(4, 20.0, 1e-4, 1 / RATE_HZ)
    t0 = time.perf_counter()
    ours = kalman.smooth_shared(z, 1 / RATE_HZ, 4, q, 1e-4)
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = kalman.smooth_filterpy(z, 1 / RATE_HZ, 4, q, 1e-4)
    t_ref = time.perf_counter() - t0
    rel = float((np.abs(ours - ref).max(axis=(0, 2)) / np.abs(ref).max(axis=(0, 2))).max())
    print("| implementation | time [s] | µs per step per channel |")
    print("|---|---|---|")
    for name, t in (("filterpy batch_filter + rts_smoother", t_ref), ("shared gain", t_ours)):
        print(f"| {name} | {t:.3f} | {1e6 * t / (n * channels):.2f} |")
    print(f"\nSpeed-up {t_ref / t_ours:.0f}×; largest difference {rel:.1e} of each state's "
          "range.\n")


def edges(n_runs: int) -> None:
    print(f"### 5. Edge error (q̈ RMS at k cutoff periods from the edge / interior RMS, "
          f"{n_runs} runs, f_max = 6 Hz)\n")
    ks = (0.0, 1.0, 2.0, 3.0, 4.0)
    print("| filter | trim [cutoff periods] | " + " | ".join(f"k = {k:g}" for k in ks) + " |")
    print("|---|---|" + "---|" * len(ks))
    n = 8000
    for label, method, extra in (
        ("Savitzky–Golay, order 7", "savgol", {}),
        ("Kalman/RTS, constant acceleration", "kalman", {"model": "ca"}),
        ("Kalman/RTS, constant jerk", "kalman", {"model": "cj"}),
    ):
        s = settings_for_bandwidth(6.0, RATE_HZ, kind=method, noise_std=SIGMA_Q,
                                   **extra)  # type: ignore[arg-type]
        sq = np.zeros(n)
        for seed in range(n_runs):
            z, ddq = multisine(n, 6.0, seed=100 + seed)
            sq += (differentiate(z, RATE_HZ, s).second - ddq) ** 2
        e = np.sqrt(sq / n_runs)
        period = RATE_HZ / s.cutoff_hz(RATE_HZ)
        interior = np.sqrt(np.mean(e[n // 4 : -n // 4] ** 2))
        width = max(int(period / 4), 1)
        cells = [np.sqrt(np.mean(e[int(k * period) : int(k * period) + width] ** 2)) / interior
                 for k in ks]
        print(f"| {label} | {s.trim_samples(RATE_HZ) / period:.1f} | "
              + " | ".join(f"{c:.2f}" for c in cells) + " |")
    print()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer cases, shorter signals")
    args = parser.parse_args(argv)
    n = 4000 if args.quick else 8000
    f_maxes = (1.0, 6.0) if args.quick else (1.0, 3.0, 6.0, 10.0)
    print("## Differentiation accuracy\n")
    print(f"Rule constants: Savitzky–Golay order {savgol.DEFAULT_POLYORDER}, κ = "
          f"{SavgolSettings.cutoff_factor:g}; Kalman model {kalman.DEFAULT_MODEL!r}, κ = "
          f"{KalmanSettings.cutoff_factor:g}.\n")
    sweep(n, f_maxes)
    rule_vs_fixed(n, f_maxes)
    realistic(2.0 if args.quick else 4.0)
    speed(2000 if args.quick else 16000, 4 if args.quick else 16)
    edges(5 if args.quick else 20)


if __name__ == "__main__":
    main()
