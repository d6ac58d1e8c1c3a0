"""Choosing filter settings from a signal's bandwidth.

The rule (justified by the sweep in ``benchmarks/bench_differentiation.py``, figures in
``docs/signals.md``):

1. Noise floor. The white-noise standard deviation σ of each channel is estimated from its
   4th differences, which cancel any smooth motion: σ = 1.4826·MAD(Δ⁴x) / √70 (a 4th difference
   of white noise has variance 70σ²), or RMS(Δ⁴x) / √70 when the MAD collapses (quantized
   data). Or σ is given. The one-sided PSD floor is 2σ²/f_s.
2. Bandwidth. A Welch PSD (Hann, ~8 segments) gives the power above the floor in the bins that
   clearly stand out of it (PSD > ``SNR_THRESHOLD`` × floor). Weighted by (2πf)^(2·deriv), that
   is the power of the derivative we want (q̈: deriv = 2; ω̇: deriv = 1). The band worth
   following ends at the edge F that maximizes the signal power below F minus the noise power a
   filter with its cutoff at κ·F passes. The bandwidth f_b is where the cumulated weighted power
   below F reaches ``POWER_FRACTION`` of it (when no edge holds more signal than noise, F is the
   Nyquist frequency). A multi-channel signal takes the largest f_b of its channels. Without
   the edge F, weak broadband content above the motion's band moved f_b from 9 Hz to ~500 Hz
   on the realistic hang logs after their first minute (lines at 50–190 Hz, 16–23× the floor,
   3 % of the weighted power; noise-free logs have them too).
3. Filter. The cutoff (−6 dB frequency of the smoothing response) is f_c = κ·f_b, with κ from
   the filter's ``cutoff_factor`` (4 for Savitzky–Golay of order 7, 3 for the constant-jerk
   Kalman smoother).
   Savitzky–Golay takes the smallest odd window whose −6 dB point is at or below f_c; the
   Kalman/RTS smoother takes q = r²·dt·(2π f_c)^(2n), which puts its −6 dB point at f_c.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from legid.errors import SignalError
from legid.signals._checks import as_channels, check_finite, check_length, check_rate
from legid.signals.settings import FILTER_TYPES, FilterKind, FilterSettings, FloatArray
from legid.signals.spectral import welch

POWER_FRACTION = 0.99
SNR_THRESHOLD = 10.0
# The largest f_c / f_b of the filters (Savitzky–Golay's): the noise a band edge costs is
# counted for the filter that passes the most.
_WIDEST_CUTOFF_FACTOR = max(t.cutoff_factor for t in FILTER_TYPES.values())
WELCH_SEGMENTS = 8
MIN_SAMPLES = 64
# The cutoff is kept at or below this fraction of the sample rate (filters need a few samples
# per period) and at or above two PSD bins (the lowest frequency the PSD resolves).
MAX_CUTOFF_FRACTION = 0.2
# Lowest cutoff [Hz] ever chosen. A signal with no band above its noise (the gyro of a body at
# rest) would otherwise get a window as long as the log: 212 s for a 10-minute log, with a cost
# that grew with the window's square. 1 Hz keeps the windows of order 7 under ~3 s and the
# angular-acceleration noise of a MEMS gyro below 1e-3 rad/s².
MIN_CUTOFF_HZ = 1.0

# A MAD-based σ below this fraction of the RMS-based one means non-Gaussian (quantized) noise;
# for Gaussian noise the two agree within a few per cent.
QUANTIZED_MAD_RATIO = 0.5
# Variance of a 4th difference of unit white noise: sum of binomial(4, k)² = 70.
_DIFF4_VARIANCE = 70.0
_MAD_TO_STD = 1.4826


def estimate_noise_std(x: ArrayLike) -> FloatArray:
    """Per-channel white-noise std (C,) [unit] of ``x`` (N,) or (N, C), from 4th differences."""
    a, _ = as_channels(x)
    check_finite(a)
    check_length(a.shape[0], MIN_SAMPLES)
    d4 = np.diff(a, n=4, axis=0)
    mad = np.median(np.abs(d4 - np.median(d4, axis=0)), axis=0)
    robust = _MAD_TO_STD * mad / math.sqrt(_DIFF4_VARIANCE)
    # Quantized data (an encoder, or values logged with few decimals) moving slowly has mostly
    # zero 4th differences: the MAD collapses while the RMS still sees the quantization noise.
    rms = np.sqrt(np.mean(d4**2, axis=0) / _DIFF4_VARIANCE)
    return np.asarray(np.where(robust < QUANTIZED_MAD_RATIO * rms, rms, robust), np.float64)


def _segment_length(n: int) -> int:
    return int(min(n, max(MIN_SAMPLES, 2 ** round(math.log2(2 * n / (WELCH_SEGMENTS + 1))))))


def estimate_bandwidth(
    x: ArrayLike,
    rate_hz: float,
    *,
    deriv: int = 2,
    noise_std: float | ArrayLike | None = None,
) -> FloatArray:
    """Per-channel bandwidth f_b (C,) [Hz] of the ``deriv``-th derivative of ``x``.

    NaN for a channel with no PSD bin above ``SNR_THRESHOLD`` × its noise floor (no visible
    motion). See the module docstring for the rule.
    """
    a, _ = as_channels(x)
    rate = check_rate(rate_hz)
    check_finite(a)
    check_length(a.shape[0], MIN_SAMPLES)
    if noise_std is None:
        sigma = estimate_noise_std(a)
    else:
        sigma = np.broadcast_to(np.asarray(noise_std, dtype=np.float64), (a.shape[1],))
    # The PSD of the deriv-th difference is weighted by |2 sin(πf/f_s)|^(2·deriv), about
    # (2πf/f_s)^(2·deriv): the spectrum of the derivative, with a far smaller dynamic range
    # than x's own PSD (so the window's leakage from strong low lines stays below the floor).
    y = np.diff(a, n=deriv, axis=0)
    nperseg = _segment_length(y.shape[0])
    # No detrending of a difference: removing a fitted line from it would inject low-frequency
    # power far above its (tiny, ∝ f^(2·deriv)) low-frequency noise floor.
    f, psd = welch(y, rate, nperseg, detrend_linear=deriv == 0)
    gain = (2.0 * np.sin(np.pi * f / rate)) ** (2 * deriv)
    floor = 2.0 * sigma[None, :] ** 2 / rate * gain[:, None]
    weighted = np.where(psd > SNR_THRESHOLD * floor, psd - floor, 0.0)
    weighted[0] = 0.0  # the DC bin holds offsets, not motion
    total = weighted.sum(axis=0)
    out = np.full(a.shape[1], np.nan)
    # The noise power a filter with its cutoff at κ·f lets through (κ of Savitzky–Golay, the
    # larger factor), for every candidate band edge f.
    passed = np.cumsum(floor, axis=0)[
        np.minimum(np.searchsorted(f, _WIDEST_CUTOFF_FACTOR * f), f.size - 1)
    ]
    for c in np.flatnonzero(total > 0.0):
        signal = np.cumsum(weighted[:, c])
        # The band worth following ends where the signal power it holds exceeds the noise power
        # its filter passes by the most: weak content above it costs more noise than it brings.
        end = int(np.argmax(signal - passed[:, c]))
        if signal[end] <= 0.0:  # no edge holds more signal than noise: the whole spectrum
            end = f.size - 1
        cumulated = signal[: end + 1] / signal[end]
        out[c] = f[int(np.searchsorted(cumulated, POWER_FRACTION))]
    return out


def settings_for_bandwidth(
    bandwidth_hz: float,
    rate_hz: float,
    *,
    kind: FilterKind,
    noise_std: float = 1.0,
    duration_s: float | None = None,
    cutoff_factor: float | None = None,
) -> FilterSettings:
    """Settings of filter ``kind`` whose −6 dB cutoff is κ × ``bandwidth_hz`` (clipped), κ =
    ``cutoff_factor`` or the filter's own.

    ``noise_std`` [unit] becomes the Kalman measurement noise (the gains depend only on the
    cutoff); the cutoff is at least :data:`MIN_CUTOFF_HZ`, and ``duration_s`` bounds it to two PSD
    bins of that duration.
    """
    rate = check_rate(rate_hz)
    lowest = MIN_CUTOFF_HZ
    if duration_s is not None:
        lowest = max(
            lowest, 2.0 * rate / _segment_length(max(int(duration_s * rate), MIN_SAMPLES))
        )
    if kind not in FILTER_TYPES:
        raise SignalError(f"filter kind must be one of {', '.join(FILTER_TYPES)}, got {kind!r}")
    settings_type = FILTER_TYPES[kind]
    kappa = settings_type.cutoff_factor if cutoff_factor is None else cutoff_factor
    cutoff = float(np.clip(kappa * bandwidth_hz, lowest, MAX_CUTOFF_FRACTION * rate))
    if not cutoff > 0.0:
        raise SignalError(
            f"cannot choose a filter for bandwidth {bandwidth_hz!r} Hz; give a positive "
            "bandwidth or explicit settings"
        )
    return settings_type.for_cutoff(cutoff, rate, noise_std=noise_std,
                                    bandwidth_hz=float(bandwidth_hz))


def choose_settings(
    x: ArrayLike,
    rate_hz: float,
    *,
    kind: FilterKind,
    noise_std: float | ArrayLike | None = None,
    deriv: int = 2,
) -> FilterSettings:
    """Filter settings for ``x`` (N,) or (N, C) by the bandwidth rule of this module.

    Args:
        x: the signal whose ``deriv``-th derivative is wanted (q: 2, gyro: 1).
        rate_hz: sample rate [Hz].
        kind: ``"savgol"`` or ``"kalman"``.
        noise_std: white-noise std [unit] (scalar or per channel); estimated when None.
    """
    a, _ = as_channels(x)
    rate = check_rate(rate_hz)
    sigma = estimate_noise_std(a) if noise_std is None else noise_std
    bands = estimate_bandwidth(a, rate, deriv=deriv, noise_std=sigma)
    duration = a.shape[0] / rate
    band = float(np.nanmax(bands)) if np.isfinite(bands).any() else 0.0
    return settings_for_bandwidth(
        band, rate, kind=kind, noise_std=float(np.median(np.asarray(sigma))),
        duration_s=duration,
    )
