"""Welch's power spectral density and a valid-mode FFT correlation, on ``scipy.fft`` alone.

The analysis needs two functions of ``scipy.signal`` (``welch`` for the bandwidth rule,
``fftconvolve`` for the Savitzky–Golay interior), and importing ``scipy.signal`` loads
``scipy.stats``, ``scipy.optimize``, ``scipy.spatial`` and more: about 1 s of a command's start
on this project's machines, before any work (``docs/benchmarks.md``, Scale). These are the same
computations as ``scipy.signal.welch`` (periodic Hann window, half-overlapping segments, optional
linear detrending per segment, one-sided density) and ``fftconvolve(..., mode="valid")``, to
round-off (``tests/test_signals_filters.py`` compares them with ``scipy.signal``).
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray
from scipy import fft

FloatArray = NDArray[np.float64]


def welch(y: FloatArray, rate_hz: float, nperseg: int, *, detrend_linear: bool
          ) -> tuple[FloatArray, FloatArray]:
    """Frequencies (F,) [Hz] and one-sided PSD (F, C) [unit²/Hz] of ``y`` (T, C), averaged over
    segments of ``nperseg`` samples overlapping by half, each with a least-squares line removed
    when ``detrend_linear``, windowed by a periodic Hann window."""
    step = nperseg - nperseg // 2
    segments = sliding_window_view(y, nperseg, axis=0)[::step]  # (S, C, nperseg)
    if detrend_linear:
        t = np.arange(nperseg, dtype=np.float64)
        t -= t.mean()
        slope = segments @ t / (t @ t)  # (S, C)
        segments = (segments - segments.mean(axis=-1, keepdims=True)
                    - slope[..., None] * t)
    window = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(nperseg) / nperseg)
    spectrum = fft.rfft(segments * window, n=nperseg, axis=-1)
    psd = (spectrum.real**2 + spectrum.imag**2) / (rate_hz * np.sum(window**2))
    if nperseg % 2:
        psd[..., 1:] *= 2.0
    else:
        psd[..., 1:-1] *= 2.0
    return fft.rfftfreq(nperseg, 1.0 / rate_hz), np.asarray(psd.mean(axis=0).T)


def correlate_valid(x: FloatArray, w: FloatArray) -> FloatArray:
    """``Σ_j w[j] x[i + j]`` for every ``i`` where ``w`` (m,) fits inside ``x`` (T, C): (T − m + 1,
    C), by FFT (``fftconvolve(x, w[::-1, None], mode="valid", axes=0)``)."""
    n, m = x.shape[0], w.shape[0]
    size = fft.next_fast_len(n + m - 1, real=True)
    product = fft.rfft(x, size, axis=0) * fft.rfft(w[::-1], size)[:, None]
    return np.asarray(fft.irfft(product, size, axis=0)[m - 1 : n])


__all__ = ["correlate_valid", "welch"]
