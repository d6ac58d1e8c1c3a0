"""Savitzky–Golay and Kalman/RTS differentiation against independent references.

References: scipy's ``savgol_filter`` (where it is accurate), exact polynomials, filterpy's
``batch_filter`` + ``rts_smoother``, the Wiener-smoother response, and analytic derivatives of
multisines.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_filter

from legid.errors import SignalError
from legid.signals import (
    KalmanSettings,
    SavgolSettings,
    choose_settings,
    differentiate,
    kalman,
    savgol,
    smooth,
)

RATE_HZ = 1000.0
DT = 1.0 / RATE_HZ
# Round-off of the two least-squares kernels (ours scaled to [-1, 1], scipy's on raw indices,
# whose conditioning grows as (W/2)^p: keep W small here); measured ~2e-11 relative.
ROUNDOFF_REL = 1e-9
# Shared-gain vs per-channel filterpy: the same arithmetic in another order; the diffuse prior
# (P0_SCALE) amplifies round-off in the first samples of the highest derivatives (measured 8e-9).
FILTERPY_REL = 1e-7


def multisine(t: np.ndarray, f_max: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Five equal 0.3 rad tones up to f_max: (q, ddq), both (N,)."""
    rng = np.random.default_rng(seed)
    freqs = np.linspace(f_max / 5, f_max, 5)
    phases = rng.uniform(0.0, 2.0 * np.pi, 5)
    arg = 2.0 * np.pi * freqs[None, :] * t[:, None] + phases
    w2 = (2.0 * np.pi * freqs) ** 2
    return 0.3 * np.sin(arg).sum(axis=1), -(0.3 * w2 * np.sin(arg)).sum(axis=1)


@pytest.mark.parametrize(("window", "polyorder"), [(31, 5), (51, 3), (21, 7)])
def test_savgol_matches_scipy(window: int, polyorder: int) -> None:
    x = np.random.default_rng(1).standard_normal((400, 3))
    ours = savgol.derivatives(x, RATE_HZ, window, polyorder)
    for deriv, value in enumerate(ours):
        ref = savgol_filter(x, window, polyorder, deriv=deriv, delta=DT, axis=0, mode="interp")
        assert np.abs(value - ref).max() <= ROUNDOFF_REL * np.abs(ref).max()


def test_savgol_exact_on_polynomials_with_long_window() -> None:
    # A degree-7 polynomial is reproduced exactly by an order-7 fit, edges included; a window
    # of 801 samples is where scipy's unscaled Vandermonde loses every digit.
    t = np.arange(3000) * DT
    c = np.array([0.2, -1.0, 0.5, 0.3, -0.1, 0.02, -0.003, 0.0002])
    p = np.polynomial.Polynomial(c)
    x = p(t)[:, None]
    value, first, second = savgol.derivatives(x, RATE_HZ, 801, 7)
    for est, ref in ((value, p(t)), (first, p.deriv(1)(t)), (second, p.deriv(2)(t))):
        assert np.abs(est[:, 0] - ref).max() <= 1e-7 * np.abs(ref).max()


@pytest.mark.parametrize("model", ["ca", "cj"])
def test_shared_gain_matches_filterpy(model: str) -> None:
    t = np.arange(600) * DT
    rng = np.random.default_rng(2)
    z = np.stack([multisine(t, 3.0, 3)[0], multisine(t, 8.0, 4)[0]], axis=1)
    z += 1e-4 * rng.standard_normal(z.shape)
    n = 3 if model == "ca" else 4
    q = kalman.process_noise_for_cutoff(n, 20.0, 1e-4, DT)
    ours = kalman.smooth_shared(z, DT, n, q, 1e-4)
    ref = kalman.smooth_filterpy(z, DT, n, q, 1e-4)
    scale = np.abs(ref).max(axis=(0, 2))
    assert (np.abs(ours - ref).max(axis=(0, 2)) <= FILTERPY_REL * scale).all()


@pytest.mark.parametrize("model", ["ca", "cj"])
def test_kalman_response_is_the_wiener_smoother(model: str) -> None:
    # Steady state: |H(f)| = 1 / (1 + (f/f_c)^(2n)), zero phase. A sine at f_c comes out at
    # one half; the discrete filter deviates from the continuous formula by O((f_c·dt)²) ≈ 1e-3.
    n = 3 if model == "ca" else 4
    cutoff = 10.0
    settings = KalmanSettings(
        model=model,  # type: ignore[arg-type]
        process_noise=kalman.process_noise_for_cutoff(n, cutoff, 1e-3, DT),
        measurement_noise=1e-3,
    )
    t = np.arange(6000) * DT
    interior = slice(1000, -1000)
    for f, expected in ((cutoff, 0.5), (cutoff / 2, 1.0 / (1.0 + 0.5 ** (2 * n)))):
        y = smooth(np.sin(2 * np.pi * f * t), RATE_HZ, settings)
        basis = np.stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)], axis=1)
        (a, b), *_ = np.linalg.lstsq(basis[interior], y[interior], rcond=None)
        assert a == pytest.approx(expected, abs=1e-2)
        assert abs(b) <= 1e-6  # zero phase: no quadrature component


def test_savgol_is_zero_phase_and_half_amplitude_at_cutoff() -> None:
    window = 101
    cutoff = savgol.cutoff_hz(window, 7, RATE_HZ)
    t = np.arange(4000) * DT
    settings = SavgolSettings(window_s=window / RATE_HZ, polyorder=7)
    y = smooth(np.sin(2 * np.pi * cutoff * t), RATE_HZ, settings)
    basis = np.stack([np.sin(2 * np.pi * cutoff * t), np.cos(2 * np.pi * cutoff * t)], axis=1)
    (a, b), *_ = np.linalg.lstsq(basis[200:-200], y[200:-200], rcond=None)
    assert a == pytest.approx(0.5, abs=1e-3)  # the cutoff grid interpolation error
    assert abs(b) <= 1e-9


# Identification needs q̈ errors far below the regressor's own spread; the sweep in
# docs/signals.md measures 0.02–0.08 % for the chosen settings and 2.5–3 % with the cutoff 2×
# too low, so 1 % separates a working rule from a broken one.
DDQ_REL_TOL = 1e-2


@pytest.mark.parametrize("method", ["savgol", "kalman"])
@pytest.mark.parametrize("f_max", [1.0, 6.0])
def test_auto_settings_differentiate_multisines(method: str, f_max: float) -> None:
    t = np.arange(8000) * DT
    q, ddq = multisine(t, f_max)
    z = q + 1e-4 * np.random.default_rng(5).standard_normal(q.shape)
    settings = choose_settings(z, RATE_HZ, kind=method)
    k = settings.trim_samples(RATE_HZ)
    est = differentiate(z, RATE_HZ, settings).second
    err = np.sqrt(np.mean((est - ddq)[k:-k] ** 2))
    assert err <= DDQ_REL_TOL * np.sqrt(np.mean(ddq**2))
    # Double differencing of the same data: noise 0.61·σ/dt² ≈ 61 rad/s², hundreds of times worse.
    dd = np.gradient(np.gradient(z, DT), DT)
    assert np.sqrt(np.mean((dd - ddq)[k:-k] ** 2)) > 50 * err


def test_differentiate_keeps_shape_and_refuses_bad_input() -> None:
    settings = SavgolSettings(window_s=0.05, polyorder=5)
    x = np.sin(np.arange(500) * DT)
    assert differentiate(x, RATE_HZ, settings).second.shape == (500,)
    assert differentiate(np.stack([x, x], 1), RATE_HZ, settings).first.shape == (500, 2)
    with pytest.raises(SignalError, match="samples"):
        differentiate(x[:20], RATE_HZ, settings)
    bad = x.copy()
    bad[7] = np.nan
    with pytest.raises(SignalError, match="NaN"):
        differentiate(bad, RATE_HZ, settings)
    with pytest.raises(SignalError, match="rate"):
        differentiate(x, 0.0, settings)
    with pytest.raises(SignalError, match="window_s"):
        SavgolSettings(window_s=0.0)
    with pytest.raises(SignalError, match="process_noise"):
        KalmanSettings(process_noise=float("nan"), measurement_noise=1e-4)


@pytest.mark.parametrize("nperseg", [256, 255])
@pytest.mark.parametrize("detrend", [True, False])
def test_welch_and_the_valid_correlation_are_scipy_signals(nperseg: int, detrend: bool) -> None:
    """``legid.signals.spectral`` (scipy.fft only, to avoid importing scipy.signal) computes what
    ``scipy.signal.welch`` and ``fftconvolve(mode="valid")`` do."""
    from scipy.signal import fftconvolve, welch

    from legid.signals.spectral import correlate_valid
    from legid.signals.spectral import welch as own_welch

    rng = np.random.default_rng(11)
    t = np.arange(3001) / 1000.0
    y = np.column_stack([np.sin(2 * np.pi * 3.0 * t) + 0.4 * t, rng.normal(size=t.size)])
    f, psd = welch(y, fs=1000.0, window="hann", nperseg=nperseg,
                   detrend="linear" if detrend else False, axis=0)
    own_f, own_psd = own_welch(y, 1000.0, nperseg, detrend_linear=detrend)
    np.testing.assert_allclose(own_f, f, rtol=1e-15)
    np.testing.assert_allclose(own_psd, psd, rtol=1e-10, atol=1e-14 * psd.max())
    w = rng.normal(size=nperseg // 4)
    expected = fftconvolve(y, w[::-1, None], mode="valid", axes=0)
    np.testing.assert_allclose(correlate_valid(y, w), expected, rtol=1e-12, atol=1e-12)
