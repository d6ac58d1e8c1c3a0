"""``differentiate`` and ``smooth``: one entry point for both filters."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from legid.signals import kalman, savgol
from legid.signals._checks import as_channels, check_finite, check_length, check_rate
from legid.signals.settings import Derivatives, FilterSettings, FloatArray

# The Kalman/RTS smoother needs a few samples beyond its state size to be meaningful.
_KALMAN_MIN_SAMPLES = 8


def _min_samples(settings: FilterSettings, rate_hz: float) -> int:
    if settings.method == "savgol":
        return settings.window_samples(rate_hz)
    return max(_KALMAN_MIN_SAMPLES, 2 * settings.n_states)


def differentiate(x: ArrayLike, rate_hz: float, settings: FilterSettings) -> Derivatives:
    """Zero-phase filtered value, first and second derivative of ``x``.

    Args:
        x: (N,) or (N, C) uniformly sampled signal [unit], time first.
        rate_hz: sample rate [Hz].
        settings: the filter (see :func:`legid.signals.choose_settings`).

    Returns:
        :class:`Derivatives` with arrays of the input's shape, [unit], [unit/s], [unit/s²].
    """
    a, was_1d = as_channels(x)
    rate = check_rate(rate_hz)
    check_finite(a)
    check_length(a.shape[0], _min_samples(settings, rate))
    if settings.method == "savgol":
        value, first, second = savgol.derivatives(
            a, rate, settings.window_samples(rate), settings.polyorder
        )
    else:
        assert settings.process_noise is not None and settings.measurement_noise is not None
        states = kalman.smooth_shared(
            a, 1.0 / rate, settings.n_states, settings.process_noise, settings.measurement_noise
        )
        value, first, second = (np.ascontiguousarray(states[:, i, :]) for i in range(3))
    if was_1d:
        value, first, second = value[:, 0], first[:, 0], second[:, 0]
    return Derivatives(value=value, first=first, second=second)


def smooth(x: ArrayLike, rate_hz: float, settings: FilterSettings) -> FloatArray:
    """The same filter as :func:`differentiate`, derivative order 0; output shaped like ``x``."""
    if settings.method != "savgol":
        return differentiate(x, rate_hz, settings).value
    a, was_1d = as_channels(x)
    rate = check_rate(rate_hz)
    check_finite(a)
    check_length(a.shape[0], _min_samples(settings, rate))
    (value,) = savgol.derivatives(
        a, rate, settings.window_samples(rate), settings.polyorder, orders=(0,)
    )
    return value[:, 0] if was_1d else value
