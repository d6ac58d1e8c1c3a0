"""Savitzky–Golay differentiation: local polynomial fits over a centred window.

The kernel is symmetric (even for the value and second derivative, odd for the first), so the
filter is zero-phase. Edges use scipy's ``mode="interp"`` (a polynomial fit to the first and
last windows); those samples are noisier and ``condition`` trims half a window at each end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from legid.errors import SignalError
from legid.signals.filter import FilterKind, check_trim
from legid.signals.spectral import correlate_valid

FloatArray = NDArray[np.float64]

# Frequency grid used to locate the −6 dB point of a kernel (points over [0, Nyquist]).
_RESPONSE_GRID = 4096


def window_samples(window_s: float, rate_hz: float, polyorder: int) -> int:
    """Window length [samples] for ``window_s`` [s]: odd, at least ``polyorder + 2``."""
    n = round(window_s * rate_hz)
    n = max(n, polyorder + 2)
    return n if n % 2 == 1 else n + 1


def _fit_operator(window: int, polyorder: int) -> tuple[FloatArray, FloatArray]:
    """Abscissae u (W,) in [−1, 1] and the least-squares operator (p+1, W): coefficients = P·x.

    The abscissae are scaled to [−1, 1] so that the Vandermonde matrix stays well conditioned
    for long windows (scipy's ``savgol_coeffs`` uses raw sample indices and loses all precision
    for windows of a few hundred samples at order 7).
    """
    half = window // 2
    u = (np.arange(window) - half) / max(half, 1)
    vander = u[:, None] ** np.arange(polyorder + 1)
    return u, np.asarray(np.linalg.pinv(vander), dtype=np.float64)


def _evaluation(u: FloatArray, polyorder: int, deriv: int) -> FloatArray:
    """(K, p+1) matrix evaluating the ``deriv``-th u-derivative of a polynomial at ``u`` (K,)."""
    out = np.zeros((u.shape[0], polyorder + 1))
    for i in range(deriv, polyorder + 1):
        out[:, i] = math.perm(i, deriv) * u ** (i - deriv)
    return out


def kernel(window: int, polyorder: int, deriv: int, rate_hz: float) -> FloatArray:
    """(W,) weights w: ``deriv``-th derivative estimate ``y[k] = Σ_m w[m]·x[k − W//2 + m]``."""
    _u, fit = _fit_operator(window, polyorder)
    scale = (max(window // 2, 1) / rate_hz) ** deriv  # du/dt = 1 / (half · dt)
    weights: FloatArray = np.asarray(_evaluation(np.zeros(1), polyorder, deriv) @ fit,
                                     dtype=np.float64)[0] / scale
    return weights


def derivatives(
    x: FloatArray, rate_hz: float, window: int, polyorder: int, orders: tuple[int, ...] = (0, 1, 2)
) -> tuple[FloatArray, ...]:
    """The ``orders``-th derivatives of ``x`` (N, C) along axis 0, each (N, C), in that order.

    Interior samples use the centred kernel; the first and last ``W//2`` samples evaluate the
    polynomial fitted to the first and last window (scipy's ``mode="interp"``). Only the asked
    orders are computed (smoothing alone needs one array, not three).
    """
    n = x.shape[0]
    if window > n:
        raise SignalError(
            f"Savitzky–Golay window of {window} samples needs at least that many samples, "
            f"found {n}; use a longer recording or a shorter window_s"
        )
    half = window // 2
    u, fit = _fit_operator(window, polyorder)
    # Fit the edge polynomials once, then evaluate them: (p+1, C) coefficients, never a
    # (W/2, W) operator (1.8 GB for the window of a long log's static gyro).
    coef_head = fit @ x[:window]
    coef_tail = fit @ x[n - window :]
    out: list[FloatArray] = []
    for d in orders:
        scale = (max(half, 1) / rate_hz) ** d
        w = kernel(window, polyorder, d, rate_hz)
        y = np.empty_like(x)
        y[half : n - half] = correlate_valid(x, w)
        y[:half] = _evaluation(u[:half], polyorder, d) @ coef_head / scale
        y[n - half :] = _evaluation(u[window - half :], polyorder, d) @ coef_tail / scale
        out.append(y)
    return tuple(out)


def response(window: int, polyorder: int, f_hz: FloatArray, rate_hz: float) -> FloatArray:
    """Smoothing (derivative order 0) frequency response at ``f_hz`` (K,); real (zero phase)."""
    h = kernel(window, polyorder, 0, rate_hz)
    m = np.arange(window) - window // 2
    return np.asarray(np.cos(2.0 * np.pi * np.outer(f_hz, m) / rate_hz) @ h, dtype=np.float64)


def _grid_response(window: int, polyorder: int) -> FloatArray:
    """Smoothing response on ``np.linspace(0, Nyquist, _RESPONSE_GRID)``, by one real FFT.

    The kernel is symmetric, so its response is real: placing tap m at index m mod L of a
    length-L buffer, with L a multiple of 2·(grid − 1) no shorter than the kernel, makes every
    (L / (2·(grid − 1)))-th DFT bin a grid frequency, exactly.
    """
    length = 2 * (_RESPONSE_GRID - 1)
    factor = -(-window // length)  # a longer DFT whose every factor-th bin is a grid point
    big = factor * length
    h = kernel(window, polyorder, 0, 1.0)
    buffer = np.zeros(big)
    m = np.arange(window) - window // 2
    buffer[m % big] = h
    return np.asarray(np.fft.rfft(buffer).real[::factor], dtype=np.float64)


def cutoff_hz(window: int, polyorder: int, rate_hz: float) -> float:
    """First frequency [Hz] where the smoothing response falls to 1/2 (−6 dB)."""
    f = np.linspace(0.0, 0.5 * rate_hz, _RESPONSE_GRID)
    h = _grid_response(window, polyorder)
    below = np.flatnonzero(h <= 0.5)
    if below.size == 0:
        return 0.5 * rate_hz
    i = int(below[0])
    # Linear interpolation between the last grid point above 1/2 and the first below.
    f0, f1, h0, h1 = f[i - 1], f[i], h[i - 1], h[i]
    return float(f0 + (h0 - 0.5) * (f1 - f0) / (h0 - h1))


def window_for_cutoff(cutoff_hz_: float, rate_hz: float, polyorder: int) -> int:
    """Smallest odd window [samples] whose −6 dB frequency is at or below ``cutoff_hz_``."""
    lo = polyorder + 2 if polyorder % 2 == 1 else polyorder + 3  # odd, > polyorder
    if cutoff_hz(lo, polyorder, rate_hz) <= cutoff_hz_:
        return lo
    # The −6 dB frequency scales about as 1/window: bracket, then bisect over odd lengths.
    hi = lo
    while cutoff_hz(hi, polyorder, rate_hz) > cutoff_hz_:
        hi = 2 * hi + 1
    while hi - lo > 2:
        mid = (lo + hi) // 2
        mid += 1 - mid % 2
        if cutoff_hz(mid, polyorder, rate_hz) > cutoff_hz_:
            lo = mid
        else:
            hi = mid
    return hi


#: Default polynomial order: flat enough a passband to follow q̈ (docs/signals.md).
DEFAULT_POLYORDER = 7


@dataclass(frozen=True)
class SavgolSettings:
    """A Savitzky–Golay filter (:class:`legid.signals.filter.Filter`).

    Attributes:
        window_s: window length [s] (rounded to an odd number of samples).
        polyorder: polynomial order (>= 2 for a second derivative).
        trim_s: samples within this time [s] of either edge are dropped by ``condition``;
            None: half a window.
        bandwidth_hz: the signal bandwidth the settings were chosen for (informational).
    """

    window_s: float
    polyorder: int = DEFAULT_POLYORDER
    trim_s: float | None = None
    bandwidth_hz: float | None = None

    kind: ClassVar[FilterKind] = "savgol"
    #: κ = cutoff / band of the bandwidth rule: Savitzky–Golay's passband is less flat than the
    #: Kalman/RTS smoother's for the same −6 dB point, so it needs more margin (docs/signals.md).
    cutoff_factor: ClassVar[float] = 4.0

    def __post_init__(self) -> None:
        if not (isinstance(self.window_s, float | int) and self.window_s > 0.0
                and math.isfinite(self.window_s)):
            raise SignalError(
                f"Savitzky–Golay needs a finite window_s > 0 [s], got {self.window_s!r}; "
                "set it or let the bandwidth rule choose it"
            )
        if self.polyorder < 2:
            raise SignalError(
                f"Savitzky–Golay polyorder must be >= 2 for a second derivative, got "
                f"{self.polyorder}; use 3 to 7"
            )
        check_trim(self.trim_s)

    @classmethod
    def for_cutoff(cls, cutoff_hz_: float, rate_hz: float, *, noise_std: float,
                   bandwidth_hz: float, polyorder: int = DEFAULT_POLYORDER) -> SavgolSettings:
        """The smallest window whose −6 dB point is at or below ``cutoff_hz_`` (``noise_std``
        does not matter to Savitzky–Golay)."""
        window = window_for_cutoff(cutoff_hz_, rate_hz, polyorder)
        return cls(window_s=window / rate_hz, polyorder=polyorder,
                   bandwidth_hz=float(bandwidth_hz))

    def window_samples(self, rate_hz: float) -> int:
        """Window length in samples (odd, > polyorder) at ``rate_hz``."""
        return window_samples(self.window_s, rate_hz, self.polyorder)

    def derivatives(self, x: FloatArray, rate_hz: float, orders: tuple[int, ...]
                    ) -> tuple[FloatArray, ...]:
        """The ``orders``-th derivatives of ``x`` (N, C) (see :func:`derivatives`)."""
        return derivatives(x, rate_hz, self.window_samples(rate_hz), self.polyorder, orders)

    def min_samples(self, rate_hz: float) -> int:
        """One window."""
        return self.window_samples(rate_hz)

    def cutoff_hz(self, rate_hz: float) -> float:
        """−6 dB frequency [Hz] of the smoothing kernel."""
        return cutoff_hz(self.window_samples(rate_hz), self.polyorder, rate_hz)

    def trim_samples(self, rate_hz: float) -> int:
        """``trim_s``, else half a window."""
        if self.trim_s is not None:
            return math.ceil(self.trim_s * rate_hz - 1e-9)
        return self.window_samples(rate_hz) // 2

    def support_s(self) -> float:
        """Half the window [s]."""
        return 0.5 * self.window_s

    def reach_s(self, rate_hz: float) -> float:
        """Half the window plus one sample [s]: samples beyond it have zero weight."""
        return (self.window_samples(rate_hz) // 2 + 1) / rate_hz

    def describe(self) -> str:
        return f"savgol (window {1e3 * self.window_s:.4g} ms, order {self.polyorder})"

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.kind, "window_s": self.window_s, "polyorder": self.polyorder,
                "trim_s": self.trim_s, "bandwidth_hz": self.bandwidth_hz}
