"""Errors in variables from the joint encoders: their size in q̇ and q̈, and in the regressor rows.

An absolute encoder of resolution ``step`` reads q with an error e that is uniform on
[−step/2, step/2) (variance step²/12) and white as long as the joint moves more than a few steps
per sample (the analysis only uses samples faster than ``min_speed``; 0.02 rad/s at 1 kHz is 1.7
steps of a 19-bit encoder). The differentiation filter is linear, so the errors it leaves in the
filtered q̇ and q̈ at one sample are zero-mean with covariance ``step²/12 · G``, G the filter's
2×2 noise gain (:func:`derivative_noise_gain`, from its impulse response). The inverse-dynamics
regressor is linear in q̈ and smooth in q̇, so a sample's row error is, to first order,
ΔW = Σ_j (∂W/∂q̇_j δq̇_j + ∂W/∂q̈_j δq̈_j) (:func:`error_rows`), and least squares on W is biased by
E[ΔWᵀΔW] (attenuation) unless that is subtracted (``legid.identification.direct``).
The error of the filtered q itself is ~1e-5 of its effect through q̈ and is neglected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.base_parameters import BaseParameters
from legid.regressors import BaseMotion, LimbRegressor
from legid.signals import FilterSettings, differentiate, smooth

FloatArray = NDArray[np.float64]

#: Velocity sources (how the analysis' q̇ depends on the encoder's error).
VELOCITY_FROM_DIFFERENCES = "logged_backward_difference"  # smooth((q[k] − q[k−1]) / dt)
VELOCITY_DERIVATIVE = "derivative"  # first derivative of q by the filter
VELOCITY_HALF_SAMPLE_EARLIER = "derivative_half_sample_earlier"
VELOCITY_INDEPENDENT = "independent"  # a separate sensor: no error from the encoder
#: Tolerance of the grid test of :func:`quantization_step`, in steps: wide enough for positions
#: stored as float32 (±1.2e-7 rad at 1 rad, 0.25 % of a 17-bit step), far below the 20 % of
#: continuous values that fall that close to a multiple by chance.
GRID_TOLERANCE = 0.1
#: Most whole steps the smallest position difference may hold (a joint that never moves by one).
MAX_STEPS_IN_SMALLEST = 8
#: Central-difference step in q̇ [rad/s] (the regressor is quadratic in q̇: exact up to round-off).
DQ_STEP = 1e-4
_IMPULSE_SAMPLES = 8001


@dataclass(frozen=True)
class EncoderNoise:
    """The encoders' error model of one analysis.

    Attributes:
        variance: (J,) variance of every joint's position error [rad²] (0: exact).
        gain: (J, 2, 2) covariance of (δq̇, δq̈) per unit variance of every joint's position
            error (each joint's own filter).
    """

    variance: FloatArray
    gain: FloatArray


def _refined_step(differences: FloatArray, step: float) -> float:
    """The step fitted by least squares to the differences of at most 20 steps [rad], to ten
    significant digits."""
    few = differences[differences < 20.5 * step]
    n = np.round(few / step)
    # Ten significant digits: the fit of a part of the log (a streamed block) and of the whole
    # agree beyond round-off, and the variance moves by < 1e-9 of itself.
    return float(f"{np.sum(few * n) / np.sum(n * n):.10g}")


def quantization_step(position: FloatArray) -> FloatArray:
    """(J,) the grid step of every joint's logged positions [rad]; 0 where they are not on one.

    The positions of an absolute encoder (with any zero offset, any scale such as a gear ratio)
    differ by whole steps, up to the rounding of how they were stored (a float32 driver, a
    calibration): the step is estimated from the smallest differences, refined by least squares
    on the differences of a few steps, and accepted when nearly every difference lies within
    ``GRID_TOLERANCE`` of a whole multiple of it, spread over several multiples (a joint moving
    at a constant speed is not a grid).
    """
    q = np.asarray(position, dtype=np.float64)
    out = np.zeros(q.shape[1])
    for j in range(q.shape[1]):
        d = np.abs(np.diff(q[:, j]))
        d = d[d > 1e-12 * max(1.0, float(np.max(np.abs(q[:, j]))))]
        if d.size < 10:
            continue
        smallest = float(np.median(d[d <= 1.5 * float(np.min(d))]))
        # A joint may never move by a single step between samples: the smallest difference is
        # then a few steps, and the step the largest of its fractions that fits every difference.
        for fraction in range(1, MAX_STEPS_IN_SMALLEST + 1):
            step = _refined_step(d, smallest / fraction)
            ratio = d / step
            multiples = np.round(ratio)
            on_grid = np.abs(ratio - multiples) < GRID_TOLERANCE
            if np.mean(on_grid) > 0.99 and np.unique(multiples[on_grid]).size >= 3:
                out[j] = step
                break
    return out


def velocity_source(
    position: FloatArray, velocity: FloatArray | None, rate_hz: float, backward: bool
) -> str:
    """How ``legid.signals.condition`` makes q̇ from these logs (see its velocity conventions)."""
    if not backward:
        return VELOCITY_DERIVATIVE
    if velocity is None:
        return VELOCITY_HALF_SAMPLE_EARLIER
    diff = np.diff(position, axis=0) * rate_hz
    scale = max(float(np.max(np.abs(diff))), 1e-12)
    if np.max(np.abs(np.asarray(velocity)[1:] - diff)) <= 1e-6 * scale:
        return VELOCITY_FROM_DIFFERENCES
    return VELOCITY_INDEPENDENT


def derivative_noise_gain(settings: FilterSettings, rate_hz: float, source: str) -> FloatArray:
    """(2, 2) covariance of (δq̇, δq̈) at one sample per unit variance of white position noise."""
    e = np.zeros(_IMPULSE_SAMPLES)
    e[_IMPULSE_SAMPLES // 2] = 1.0
    d = differentiate(e[:, None], rate_hz, settings)
    if source == VELOCITY_FROM_DIFFERENCES:
        v = np.zeros_like(e)
        v[1:] = np.diff(e) * rate_hz
        hv = smooth(v[:, None], rate_hz, settings)[:, 0]
    elif source == VELOCITY_DERIVATIVE:
        hv = d.first[:, 0]
    elif source == VELOCITY_HALF_SAMPLE_EARLIER:
        hv = d.first[:, 0].copy()
        hv[1:] = 0.5 * (d.first[1:, 0] + d.first[:-1, 0])
    else:
        hv = np.zeros_like(e)
    H = np.stack([hv, d.second[:, 0]])
    return np.asarray(H @ H.T)


def error_rows(
    regressor: LimbRegressor,
    base: BaseParameters,
    q: FloatArray,
    dq: FloatArray,
    ddq: FloatArray,
    motion: BaseMotion,
    W_b: FloatArray,
    variance: FloatArray,
    gain: FloatArray,
    *,
    velocity_terms: bool = True,
) -> FloatArray:
    """(N, n, n_b, 2n) E with E[ΔW_k ΔW_kᵀ] = E_k E_kᵀ for the limb's rows ``W_b`` (N, n, n_b).

    ``variance`` (n,): position-error variance of the limb's joints [rad²]; ``gain`` (2, 2) or
    (n, 2, 2) per joint (:class:`EncoderNoise`). Without
    ``velocity_terms`` only the q̈ error is propagated (the q̇ error's columns are zero).
    """
    n = q.shape[1]
    out = np.zeros((*W_b.shape, 2 * n))

    def rows(dq_: FloatArray, ddq_: FloatArray) -> FloatArray:  # the base columns alone
        return regressor.inverse_dynamics_many(q, dq_, ddq_, [motion], base.independent)[0]

    # The rows with q̈ + e_j for every joint j at once: the samples repeated once per joint,
    # one evaluation (the same numbers as one per joint).
    active = [j for j in range(n) if variance[j] > 0]
    copies = len(active)
    if not copies:
        return out

    def tiled(x: FloatArray) -> FloatArray:
        return np.tile(x, (copies, 1))

    shifted = regressor.inverse_dynamics_many(
        tiled(q), tiled(dq), (ddq[None] + np.eye(n)[active][:, None, :]).reshape(-1, n),
        [BaseMotion(tiled(motion.angular_velocity), tiled(motion.angular_acceleration),
                    tiled(motion.specific_force))], base.independent)[0]
    shifted = shifted.reshape(copies, *W_b.shape)
    for a, j in enumerate(active):
        unit = np.zeros(n)
        unit[j] = 1.0
        d_ddq = shifted[a] - W_b
        cov = variance[j] * (gain[j] if gain.ndim == 3 else gain)
        # A factor L with L Lᵀ = cov; eigh keeps a singular gain (q̇ from a separate sensor) valid.
        w, V = np.linalg.eigh(cov)
        L = V * np.sqrt(np.clip(w, 0.0, None))
        if velocity_terms:
            step = DQ_STEP * unit
            d_dq = (rows(dq + step, ddq) - rows(dq - step, ddq)) / (2.0 * DQ_STEP)
            out[..., 2 * j : 2 * j + 2] = np.stack([d_dq, d_ddq], axis=-1) @ L
        else:  # [0, d] @ L = d · L[1]
            out[..., 2 * j : 2 * j + 2] = d_ddq[..., None] * L[1]
    return out


__all__ = [
    "EncoderNoise",
    "derivative_noise_gain",
    "error_rows",
    "quantization_step",
    "velocity_source",
]
