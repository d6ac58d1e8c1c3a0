"""Regressor throughput and the acceleration-free window trade-off, measured in one run.

Run ``.venv/bin/python benchmarks/bench_regressors.py [--quick]``; prints a Markdown section for
``docs/model.md``.

1. Samples per second per limb (paper16 LF, 4 joints) for each regressor form, beside the bare
   pinocchio ``computeJointTorqueRegressor`` / ``computeKineticEnergyRegressor`` calls on the
   same reduced model (the anchor), so the ratio is independent of the machine.
2. Window length of the acceleration-free form: a multisine trajectory of the LF leg (body
   fixed), torques from the exact inverse dynamics, noise on q̇ and τ; base parameters by least
   squares on the windowed rows; error of the predicted torques on noise-free held-out data.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

from legid.base_parameters import structural_base_parameters
from legid.model import RobotModel
from legid.regressors import BaseMotion, LimbRegressor

PAPER16 = Path(__file__).resolve().parents[1] / "recorder" / "robots" / "paper16.urdf"


def _rate(fn: Callable[[], object], n: int, repeats: int = 3) -> float:
    """Best-of-``repeats`` samples per second of ``fn`` processing ``n`` samples."""
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return n / best


def _multisine(t: np.ndarray, n_joints: int, seed: int) -> tuple[np.ndarray, ...]:
    """q, q̇, q̈ (N, n) of a 5-harmonic multisine (0.2–3 Hz) per joint [rad]."""
    rng = np.random.default_rng(seed)
    q, dq, ddq = (np.zeros((t.size, n_joints)) for _ in range(3))
    for k in range(n_joints):
        for _ in range(5):
            amp, freq, phase = rng.uniform(0.05, 0.25), rng.uniform(0.2, 3.0), rng.uniform(0, 6)
            w = 2 * np.pi * freq
            q[:, k] += amp * np.sin(w * t + phase)
            dq[:, k] += amp * w * np.cos(w * t + phase)
            ddq[:, k] -= amp * w**2 * np.sin(w * t + phase)
    return q, dq, ddq


def throughput(reg: LimbRegressor, n: int) -> list[tuple[str, float]]:
    rng = np.random.default_rng(0)
    q, dq, ddq, tau = (rng.normal(size=(n, reg.n_joints)) for _ in range(4))
    base = BaseMotion(*(rng.normal(size=(n, 3)) for _ in range(3)))
    model = reg.reduced_model  # the reduced model the regressor calls (anchor on the same sizes)
    data = model.createData()
    qp = np.tile(pin.neutral(model), (n, 1))
    v = rng.normal(size=(n, model.nv))

    def bare_torque() -> None:
        for i in range(n):
            pin.computeJointTorqueRegressor(model, data, qp[i], v[i], v[i])

    def bare_energy() -> None:
        for i in range(n):
            pin.computeKineticEnergyRegressor(model, data, qp[i], v[i])

    t = np.arange(n) * 1e-3
    return [
        ("bare computeJointTorqueRegressor (anchor)", _rate(bare_torque, n)),
        ("bare computeKineticEnergyRegressor", _rate(bare_energy, n)),
        ("inverse_dynamics", _rate(lambda: reg.inverse_dynamics(q, dq, ddq, base), n)),
        ("momentum", _rate(lambda: reg.momentum(q, dq, base), n)),
        ("lagrangian_gradient", _rate(lambda: reg.lagrangian_gradient(q, dq, base), n)),
        ("acceleration_free (window 0.5 s)",
         _rate(lambda: reg.acceleration_free(t, q, dq, tau, base, window_s=0.5), n, 1)),
    ]


def window_tradeoff(reg: LimbRegressor, duration_s: float, windows: list[float],
                    sigma_dq: float, sigma_tau: float, bias_tau: float
                    ) -> list[tuple[float, float, float, float]]:
    """(window [s], cond, torque-prediction error [%], median |base-parameter error| [%])."""
    rate_hz = 1000.0
    t = np.arange(int(duration_s * rate_hz)) / rate_hz
    q, dq, ddq = _multisine(t, reg.n_joints, seed=1)
    base = BaseMotion.fixed(t.size)
    delta = reg.true_parameters({**reg.model.standard_parameters(),
                                 **{f"{j}.{s}": v for j in reg.limb.joints
                                    for s, v in (("fv", 0.8), ("fc", 1.0))}})
    bp = structural_base_parameters(reg, moving_base=False)
    H = reg.inverse_dynamics(q, dq, ddq, base)
    tau = H @ delta
    rng = np.random.default_rng(2)
    dq_noisy = dq + rng.normal(0, sigma_dq, dq.shape)
    # White noise plus an unmodelled constant torque offset per joint (sensor bias): white noise
    # favours long windows, a bias grows with the window as b·(t − t0).
    tau_noisy = tau + rng.normal(0, sigma_tau, tau.shape) + bias_tau * np.array([1, -1, 1, -1])
    q_test, dq_test, ddq_test = _multisine(t[:2000], reg.n_joints, seed=3)
    W_test = bp.reduce(reg.inverse_dynamics(q_test, dq_test, ddq_test, base.take(slice(0, 2000))))
    truth_b = bp.values(delta)
    tau_test = (W_test @ truth_b).ravel()
    rows = []
    for window in windows:
        K, Y = reg.acceleration_free(t, q, dq_noisy, tau_noisy, base, window_s=window)
        Kb = bp.reduce(K).reshape(-1, bp.rank)
        est, *_ = np.linalg.lstsq(Kb, Y.ravel(), rcond=None)
        pred = (W_test @ est).ravel()
        torque_err = 100 * np.linalg.norm(pred - tau_test) / np.linalg.norm(tau_test)
        significant = np.abs(truth_b) > 1e-6
        par_err = 100 * np.median(np.abs(est - truth_b)[significant] / np.abs(truth_b[significant]))
        rows.append((window, float(np.linalg.cond(Kb)), float(torque_err), float(par_err)))
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples, shorter log")
    args = parser.parse_args(argv)
    model = RobotModel.from_urdf_file(PAPER16)
    reg = LimbRegressor(model, "LF")
    n = 500 if args.quick else 4000
    print("## Regressor throughput (paper16 LF, 4 joints, p = 48)\n")
    print(f"{n} samples, best of 3 (one run for acceleration_free).\n")
    print("| call | samples/s | time vs anchor |")
    print("|---|---:|---:|")
    results = throughput(reg, n)
    anchor = results[0][1]
    for name, rate in results:
        print(f"| {name} | {rate:,.0f} | {anchor / rate:.1f}× |")
    duration = 4.0 if args.quick else 16.0
    windows = [0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 4.0]
    sigma_dq, sigma_tau = 0.01, 0.2
    for bias in (0.0, 0.1):
        print(f"\n## Acceleration-free window length ({duration:.0f} s at 1 kHz, body fixed, "
              f"σ(q̇) = {sigma_dq} rad/s, σ(τ) = {sigma_tau} N·m, torque bias ±{bias} N·m)\n")
        print("| window [s] | cond(K_b) | held-out torque error [%] "
              "| median base-parameter error [%] |")
        print("|---:|---:|---:|---:|")
        for window, cond, terr, perr in window_tradeoff(reg, duration, windows, sigma_dq,
                                                        sigma_tau, bias):
            print(f"| {window:g} | {cond:,.0f} | {terr:.2f} | {perr:.1f} |")


if __name__ == "__main__":
    main()
