"""Noise-floor and bandwidth estimates, and the settings rule built on them."""

from __future__ import annotations

import numpy as np
import pytest

from legid.errors import SignalError
from legid.signals import (
    FILTER_TYPES,
    choose_settings,
    estimate_bandwidth,
    estimate_noise_std,
    settings_for_bandwidth,
)
from legid.signals import bandwidth as bw

RATE_HZ = 1000.0
N = 8000
T = np.arange(N) / RATE_HZ


def tones(freqs: list[float], amps: list[float]) -> np.ndarray:
    return sum(a * np.sin(2 * np.pi * f * T + f) for f, a in zip(freqs, amps, strict=True))


def test_noise_std_from_fourth_differences() -> None:
    # MAD-based σ from N samples: relative standard error ≈ 1.2/√N ≈ 1.5 % (the 4th differences
    # are correlated, which about doubles it); 6 % is a > 3σ bound.
    rng = np.random.default_rng(0)
    sigma = np.array([1e-4, 3e-3])
    x = np.stack([tones([1.0, 4.0], [0.5, 0.2])] * 2, axis=1) + sigma * rng.standard_normal((N, 2))
    assert estimate_noise_std(x) == pytest.approx(sigma, rel=0.06)


def test_bandwidth_is_the_top_of_the_band() -> None:
    rng = np.random.default_rng(1)
    x = tones([1.2, 2.4, 3.6, 4.8, 6.0], [0.3] * 5) + 1e-4 * rng.standard_normal(N)
    f_b = estimate_bandwidth(x, RATE_HZ)[0]
    # The Hann main lobe spreads a line over ±2 bins of f_s / nperseg.
    bin_hz = RATE_HZ / bw._segment_length(N - 2)
    assert 6.0 - bin_hz <= f_b <= 6.0 + 2 * bin_hz


def test_bandwidth_weights_the_derivative_asked_for() -> None:
    # 1 Hz at 0.5 rad and 9 Hz at 0.01 rad: the 1 Hz line holds 99.96 % of the power of x but
    # only 0.3 % of the power of ẍ ((0.5·1⁴)² vs (0.01·9²)²·... in (2πf)^4-weighted terms).
    x = tones([1.0, 9.0], [0.5, 0.01]) + 1e-5 * np.random.default_rng(2).standard_normal(N)
    bin_hz = RATE_HZ / bw._segment_length(N)
    assert estimate_bandwidth(x, RATE_HZ, deriv=0)[0] <= 1.0 + 2 * bin_hz
    assert estimate_bandwidth(x, RATE_HZ, deriv=2)[0] >= 9.0 - bin_hz


def test_pure_noise_has_no_bandwidth_and_gets_the_lowest_cutoff() -> None:
    x = 1e-4 * np.random.default_rng(3).standard_normal((N, 2))
    assert np.isnan(estimate_bandwidth(x, RATE_HZ)).all()
    s = choose_settings(x, RATE_HZ, kind="kalman")
    assert s.bandwidth_hz == 0.0
    lowest = max(bw.MIN_CUTOFF_HZ, 2 * RATE_HZ / bw._segment_length(N))
    assert s.cutoff_hz(RATE_HZ) == pytest.approx(lowest, rel=1e-9)


def test_a_static_signal_of_a_long_log_gets_a_bounded_window() -> None:
    # 10 minutes of gyro noise: the window must not grow with the log (it did, to 212 s).
    x = 1e-3 * np.random.default_rng(4).standard_normal((600_000, 1))
    s = choose_settings(x, RATE_HZ, kind="savgol", deriv=1)
    # Odd window lengths put the −6 dB point within ~1/W below the asked cutoff.
    assert s.cutoff_hz(RATE_HZ) >= bw.MIN_CUTOFF_HZ * (1 - 2.0 / s.window_samples(RATE_HZ))
    assert s.window_s is not None and s.window_s < 5.0


@pytest.mark.parametrize("method", ["savgol", "kalman"])
def test_cutoff_is_the_method_factor_times_the_bandwidth(method: str) -> None:
    s = settings_for_bandwidth(5.0, RATE_HZ, kind=method, noise_std=1e-4)
    expected = FILTER_TYPES[method].cutoff_factor * 5.0
    # Savitzky–Golay windows come in odd sample counts: the −6 dB point moves by ~1/W per step.
    tol = 2.0 / s.window_samples(RATE_HZ) if method == "savgol" else 1e-9
    assert s.cutoff_hz(RATE_HZ) == pytest.approx(expected, rel=tol)
    assert s.cutoff_hz(RATE_HZ) <= expected * (1 + 1e-9)


def test_multichannel_takes_the_widest_band() -> None:
    rng = np.random.default_rng(4)
    x = np.stack([tones([1.0], [0.3]), tones([8.0], [0.3])], axis=1)
    x += 1e-4 * rng.standard_normal(x.shape)
    bands = estimate_bandwidth(x, RATE_HZ)
    s = choose_settings(x, RATE_HZ, kind="savgol")
    assert s.bandwidth_hz == pytest.approx(bands.max())


def test_estimates_refuse_short_or_nan_signals() -> None:
    with pytest.raises(SignalError, match="samples"):
        estimate_noise_std(np.zeros(10))
    x = np.zeros(200)
    x[3] = np.nan
    with pytest.raises(SignalError, match="NaN"):
        estimate_bandwidth(x, RATE_HZ)
    with pytest.raises(SignalError, match="filter kind"):
        settings_for_bandwidth(5.0, RATE_HZ, kind="butterworth")  # type: ignore[arg-type]


def test_noise_std_of_quantized_slow_motion() -> None:
    # Logged to 1e-4 rad, a 0.01 rad, 0.2 Hz motion moves ≤ 0.13 step per sample: most 4th
    # differences are exactly 0 and the MAD collapses to 0 (which would put the floor at 0 and
    # the cutoff at its maximum). The quantization error, σ = step/√12 (Widrow), is then a slow
    # sawtooth rather than white, so its white part is smaller: the RMS form must give a σ of
    # that order.
    step = 1e-4
    x = np.round(0.01 * np.sin(2 * np.pi * 0.2 * T) / step) * step
    d4 = np.diff(x, 4)
    assert np.median(np.abs(d4)) == 0.0  # the case the fallback exists for
    assert 0.3 <= estimate_noise_std(x)[0] / (step / np.sqrt(12)) <= 2.0


def test_weak_broadband_content_above_the_band_does_not_move_the_bandwidth() -> None:
    """Five tones up to 9 Hz (q̈ of 3 rad/s² each, like a hung limb's) plus a weak 50–190 Hz
    band 20× the noise floor (as in long simulated hang logs): following that band
    would pass far more noise than it holds signal, so f_b stays at the top tone. (The 99 %-of-
    power rule alone put it at 188 Hz.)"""
    from scipy.signal import butter, sosfiltfilt

    rng = np.random.default_rng(3)
    t = np.arange(60_000) / RATE_HZ
    sigma = 1e-5
    tones = sum(3.0 / (2 * np.pi * f) ** 2 * np.sin(2 * np.pi * f * t + phase)
                for f, phase in zip((1, 3, 5, 7, 9), rng.uniform(0, 6, 5), strict=True))
    band = sosfiltfilt(butter(8, [50, 190], btype="bandpass", fs=RATE_HZ, output="sos"),
                       rng.standard_normal(t.size))
    band *= np.sqrt(20 * 2 * sigma**2 / RATE_HZ * (190 - 50)) / np.std(band)
    noise = sigma * rng.standard_normal(t.size)
    clean = estimate_bandwidth(tones + noise, RATE_HZ, noise_std=sigma)[0]
    chattering = estimate_bandwidth(tones + band + noise, RATE_HZ, noise_std=sigma)[0]
    assert 9.0 <= clean < 10.0
    assert chattering == pytest.approx(clean, abs=0.5)

