"""Predicted standard errors of ``direct`` under every sensor's noise (errors in variables).

The Cramér–Rao bound of the torque noise (``prediction.py``) is 5–8× below the errors observed on
realistic logs (``docs/results.md`` §8): the encoders (q̈ and q̇ differentiated from quantised
positions) and the IMU (white noise and residual biases in ω, ω̇ and f) enter the regressor.
To first order the least-squares error is

    δθ = A⁻¹ Σ_k W_kᵀ (ε_k − J_k ξ_k),   A = Σ_k W_kᵀ W_k,

with W_k the base regressor of kept sample k, J_k = ∂(W θ)/∂ξ the torque's sensitivity to the
filtered measurement errors ξ_k (each joint's δq̇, δq̈, the IMU's δω, δω̇, δf) and ε_k the
torque noise. Every ξ is the analysis' filter applied to a white raw error e (encoder
quantisation, variance step²/12; gyro and accelerometer noise, σ = density·√rate): ξ = h ⋆ e, so
Σ_k W_kᵀ J_k ξ_k = Σ_m e_m c_m with c = (Wᵀ J) ⋆ h (the filter's autocorrelation is kept). The
constant biases add A⁻¹ (Σ_k W_kᵀ J_k) β. The covariance is A⁻¹ (Σ σ² Σ_m c_m c_mᵀ + …) A⁻¹:
a sandwich that the analysis' own standard errors estimate (jackknife) from the residuals.
The filter is a Savitzky–Golay window (the analysis' choice on these motions, 0.53 s) for the
joints and the IMU alike; the IMU's sample rate is the joints'.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.signal
from numpy.typing import NDArray

from legid.base_parameters import BaseParameters
from legid.bias_solve import ESTIMATE_BELOW
from legid.options import DEFAULT_MIN_SPEED, AccelBiasMode
from legid.regressors import BaseMotion, LimbRegressor
from legid.sample_selection import (
    CROSS_MARGIN_FRACTION,
    MARGIN_FRACTION,
    RELAX_BELOW,
    SELECTION_LEVELS,
    moving_samples,
)
from legid.signals import SavgolSettings, differentiate, smooth

FloatArray = NDArray[np.float64]

_DEG = np.pi / 180.0
_G = 9.80665
_DQ_STEP = 1e-4  # [rad/s], central differences (the rows are quadratic in q̇ and ω)
_IMPULSE = 4001
#: The analysis' margin around slow samples that the predictions assume: its savgol filter's
#: half-support on these motions (0.27 s measured, ``docs/results.md`` §8) [s].
ANALYSIS_MARGIN_S = 0.25


def analysis_kept(dq: FloatArray, rate_hz: float, *, periodic: bool = False
                  ) -> NDArray[np.bool_]:
    """(T, n) the rows of velocities ``dq`` (T, n) [rad/s] that ``legid-analyze`` keeps, per
    joint: that joint's filtered q̇ faster than its default `min_speed`,
    :data:`ANALYSIS_MARGIN_S` away from its slower samples and the share
    :data:`legid.sample_selection.CROSS_MARGIN_FRACTION` of that from the other joints'
    reversals, the margin relaxed per joint as the analysis relaxes it when fewer than
    :data:`legid.sample_selection.RELAX_BELOW` remain (``periodic``: ``dq`` is one period)."""
    T, n = dq.shape
    signal = np.vstack([dq, dq, dq]) if periodic else np.asarray(dq, dtype=np.float64)
    if signal.shape[0] > rate_hz * SensorNoise.window_s:  # the analysis' filtered q̇
        signal = smooth(signal, rate_hz, SavgolSettings(window_s=SensorNoise.window_s))
    out = np.ones((T, n), dtype=bool)
    done = np.zeros(n, dtype=bool)
    for level in SELECTION_LEVELS:
        if level == "every" or done.all():
            break
        margin = int(np.ceil(MARGIN_FRACTION[level] * ANALYSIS_MARGIN_S * rate_hz))
        cross = int(np.ceil(CROSS_MARGIN_FRACTION * margin))
        kept = moving_samples(signal, min_speed=DEFAULT_MIN_SPEED, margin=margin,
                              cross_margin=cross)
        kept = kept[T:2 * T] if periodic else kept
        for j in np.flatnonzero(~done):
            if kept[:, j].mean() >= RELAX_BELOW:
                out[:, j], done[j] = kept[:, j], True
    return out


def filtered(q: FloatArray, rate_hz: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """q, q̇, q̈ (T, n) of positions ``q`` as the analysis' joint filter gives them."""
    settings = SavgolSettings(window_s=SensorNoise.window_s)
    d = differentiate(q, rate_hz, settings)
    return smooth(q, rate_hz, settings), d.first, d.second


@dataclass(frozen=True)
class SensorNoise:
    """The sensors' errors, 1σ (defaults: the recorder's ``realistic`` profile,
    ``docs/sensors.md``).

    Attributes:
        torque: white torque noise [N·m]; encoder_bits: absolute encoder resolution per turn
            (0: exact); velocity_from_encoder: q̇ logged as the backward difference of the
            quantised q. gyro_density [rad/s/√Hz], accel_density [m/s²/√Hz]: white noise;
            gyro_bias [rad/s], accel_bias [m/s²]: residual constant biases per axis.
        window_s: the analysis' Savitzky–Golay window of the joints [s] (0.53 s: its choice
            on these motions); imu_window_s: of the IMU [s] (2.59 s: its choice for a welded
            body, whose IMU signals are constant).
    """

    torque: float = 0.05
    encoder_bits: int = 19
    velocity_from_encoder: bool = True
    gyro_density: float = 0.014 * _DEG
    accel_density: float = 175e-6 * _G
    gyro_bias: float = 0.05 * _DEG
    accel_bias: float = 1e-3 * _G
    window_s: float = 0.53
    imu_window_s: float = 2.59

    @property
    def encoder_variance(self) -> float:
        """Variance of a quantised position's error [rad²]."""
        if self.encoder_bits <= 0:
            return 0.0
        step = 2.0 * np.pi / 2.0**self.encoder_bits
        return float(step**2 / 12.0)


def _kernels(noise: SensorNoise, rate_hz: float) -> dict[str, FloatArray]:
    """Impulse responses (centred, trimmed to their support) of the filtered signals to a raw
    error at one sample: joints ``smooth`` (τ), ``dq``, ``second`` (q̈); IMU ``imu_smooth``
    (ω, f), ``imu_first`` (ω̇)."""
    joints = SavgolSettings(window_s=noise.window_s)
    imu = SavgolSettings(window_s=noise.imu_window_s)
    size = max(_IMPULSE, 2 * int(rate_hz * max(noise.window_s, noise.imu_window_s)) + 1)
    e = np.zeros(size)
    e[size // 2] = 1.0
    d = differentiate(e[:, None], rate_hz, joints)
    d_imu = differentiate(e[:, None], rate_hz, imu)
    if noise.velocity_from_encoder:
        v = np.zeros_like(e)
        v[1:] = np.diff(e) * rate_hz
        h_dq = smooth(v[:, None], rate_hz, joints)[:, 0]
    else:
        h_dq = d.first[:, 0]
    out = {"smooth": smooth(e[:, None], rate_hz, joints)[:, 0], "dq": h_dq,
           "second": d.second[:, 0], "imu_smooth": smooth(e[:, None], rate_hz, imu)[:, 0],
           "imu_first": d_imu.first[:, 0]}
    # Trim to the support, one slice per filter (kernels summed in one term stay aligned).
    trimmed = {}
    for group in (("smooth", "dq", "second"), ("imu_smooth", "imu_first")):
        support = np.flatnonzero(np.any(np.abs(np.stack([out[k] for k in group])) > 0, axis=0))
        keep = slice(int(support[0]), int(support[-1]) + 1)
        trimmed.update({k: out[k][keep] for k in group})
    return trimmed


def _sensitivities(regressor: LimbRegressor, base: BaseParameters, theta: FloatArray,
                   q: FloatArray, dq: FloatArray, ddq: FloatArray, motion: BaseMotion
                   ) -> dict[str, FloatArray]:
    """(N, n) ∂τ/∂ξ of every error channel ξ (``dq3``, ``ddq0``, ``w1``, ``dw2``, ``f0`` …)."""
    def tau(q_: FloatArray, dq_: FloatArray, ddq_: FloatArray, m: BaseMotion) -> FloatArray:
        return np.asarray(base.reduce(regressor.inverse_dynamics(q_, dq_, ddq_, m)) @ theta)

    out: dict[str, FloatArray] = {}
    t0 = tau(q, dq, ddq, motion)
    for j in range(q.shape[1]):
        unit = np.zeros(q.shape[1])
        unit[j] = 1.0
        out[f"ddq{j}"] = tau(q, dq, ddq + unit, motion) - t0
        out[f"dq{j}"] = (tau(q, dq + _DQ_STEP * unit, ddq, motion)
                         - tau(q, dq - _DQ_STEP * unit, ddq, motion)) / (2.0 * _DQ_STEP)
    fields = ("angular_velocity", "angular_acceleration", "specific_force")
    for label, k in (("w", 0), ("dw", 1), ("f", 2)):
        for a in range(3):
            arrays = [np.array(getattr(motion, name), dtype=np.float64) for name in fields]
            if k == 0:  # quadratic in ω: central differences
                lo = [x.copy() for x in arrays]
                arrays[k][:, a] += _DQ_STEP
                lo[k][:, a] -= _DQ_STEP
                out[f"{label}{a}"] = (tau(q, dq, ddq, BaseMotion(*arrays))
                                      - tau(q, dq, ddq, BaseMotion(*lo))) / (2.0 * _DQ_STEP)
            else:  # linear in ω̇ and f: a unit step is exact
                arrays[k][:, a] += 1.0
                out[f"{label}{a}"] = tau(q, dq, ddq, BaseMotion(*arrays)) - t0
    return out


def sensor_covariance(
    regressor: LimbRegressor,
    base: BaseParameters,
    theta: FloatArray,
    q: FloatArray,
    dq: FloatArray,
    ddq: FloatArray,
    motion: BaseMotion,
    kept: NDArray[np.bool_],
    rate_hz: float,
    noise: SensorNoise | None = None,
    *,
    stride: int = 5,
    accel_bias: AccelBiasMode = "auto",
) -> FloatArray:
    """(n_b, n_b) predicted covariance of ``direct``'s base parameters from the exact motion
    (q, q̇, q̈ (N, n) [rad, rad/s, rad/s²] and ``motion`` on a regular grid of ``rate_hz``),
    identified from the rows ``kept`` (N,) or per joint (N, n), with true base parameters
    ``theta`` (n_b,).
    The products Wᵀ J (smooth in time) are computed every ``stride`` samples and interpolated.
    ``accel_bias`` (the analysis' option): ``on`` the accelerometer's bias estimated with θ
    (nuisance columns −∂τ/∂f, the θ block of their sandwich; its constant error then leaves θ),
    ``auto`` (default) along the directions the sandwich gives a standard error ≤
    :data:`legid.bias_solve.ESTIMATE_BELOW` × ``noise.accel_bias`` (none when that σ is 0),
    ``off`` none: its σ propagated."""
    noise = noise or SensorNoise()
    N = q.shape[0]
    coarse = np.unique(np.concatenate([np.arange(0, N, stride), [N - 1]]))
    sub = BaseMotion(motion.angular_velocity[coarse], motion.angular_acceleration[coarse],
                     motion.specific_force[coarse])
    Wc = base.reduce(regressor.inverse_dynamics(q[coarse], dq[coarse], ddq[coarse], sub))
    J = _sensitivities(regressor, base, theta, q[coarse], dq[coarse], ddq[coarse], sub)
    k = np.arange(N)

    def fine(x: FloatArray) -> FloatArray:
        """(N, ...) of values (C, ...) on the coarse samples, interpolated."""
        flat = x.reshape(coarse.size, -1)
        out = np.stack([np.interp(k, coarse, flat[:, c]) for c in range(flat.shape[1])], axis=1)
        return np.asarray(out.reshape(N, *x.shape[1:]))

    mask = kept[:, None] if kept.ndim == 1 else kept
    W = fine(Wc) * mask[:, :, None]  # (N, n, n_b), each joint's rows where it is kept
    n_b = W.shape[-1]
    if accel_bias == "off" or (accel_bias == "auto" and noise.accel_bias <= 0):
        return _sandwich(W, J, mask, fine, noise, rate_hz)
    # the bias estimated: nuisance columns −J_f (the analysis' −G_k θ), the θ block kept
    Jf = np.stack([fine(J[f"f{a}"]) for a in range(3)], axis=-1) * mask[:, :, None]
    # b̂'s error, not b̂ (σ_β leaves θ's block along estimated directions: it is in their span)
    full = _sandwich(np.concatenate([W, -Jf], axis=-1), J, mask, fine,
                     dataclasses.replace(noise, accel_bias=0.0), rate_hz)
    if accel_bias == "on":
        return np.asarray(full[:n_b, :n_b])
    lam, V = np.linalg.eigh(full[n_b:, n_b:])  # "auto": the directions it determines well
    keep = np.sqrt(np.maximum(lam, 0.0)) <= ESTIMATE_BELOW * noise.accel_bias
    if keep.all():
        return np.asarray(full[:n_b, :n_b])
    U = V[:, keep]
    Z = np.concatenate([W, -np.einsum("kja,am->kjm", Jf, U)], axis=-1)
    return np.asarray(_sandwich(Z, J, mask, fine, noise, rate_hz)[:n_b, :n_b])


def _sandwich(W: FloatArray, J: dict[str, FloatArray], mask: NDArray[np.bool_],
              fine: Callable[[FloatArray], FloatArray], noise: SensorNoise, rate_hz: float
              ) -> FloatArray:
    """A⁻¹ S A⁻¹ of the kept rows W (N, n, p) (the base rows, and any nuisance columns) with
    the channels' sensitivities J on the coarse samples (``fine`` interpolates them)."""
    A = np.einsum("knb,knc->bc", W, W)
    u = {key: np.einsum("knb,kn->kb", W, fine(value)) for key, value in J.items()}  # (N, p)
    h = _kernels(noise, rate_hz)

    def spread(terms: list[tuple[FloatArray, FloatArray]]) -> FloatArray:
        """Σ_m c_m c_mᵀ of c = Σ u ⋆ h (one raw white error entering several channels)."""
        c = sum(scipy.signal.fftconvolve(ui, hi[::-1, None], mode="full", axes=0)
                for ui, hi in terms)
        return np.asarray(np.einsum("mb,mc->bc", c, c))

    p = A.shape[0]
    S = np.zeros((p, p))
    for j in range(W.shape[1]):
        S += noise.torque**2 * spread([(W[:, j, :], h["smooth"])])
        if noise.encoder_variance > 0:
            S += noise.encoder_variance * spread([(u[f"dq{j}"], h["dq"]),
                                                  (u[f"ddq{j}"], h["second"])])
    rate = float(rate_hz)
    for a in range(3):
        gyro = noise.gyro_density**2 * rate
        S += gyro * spread([(u[f"w{a}"], h["imu_smooth"]), (u[f"dw{a}"], h["imu_first"])])
        S += noise.accel_density**2 * rate * spread([(u[f"f{a}"], h["imu_smooth"])])
        bias_w = u[f"w{a}"].sum(axis=0)
        bias_f = u[f"f{a}"].sum(axis=0)
        S += noise.gyro_bias**2 * np.outer(bias_w, bias_w)
        S += noise.accel_bias**2 * np.outer(bias_f, bias_f)
    scale = np.sqrt(np.maximum(np.diag(A), np.finfo(float).tiny))  # columns to unit norm
    A_inv = np.linalg.pinv(A / np.outer(scale, scale), hermitian=True) / np.outer(scale, scale)
    return np.asarray(A_inv @ S @ A_inv)
