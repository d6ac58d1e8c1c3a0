"""``differentiate`` and ``smooth``: one entry point for every filter."""

from __future__ import annotations

from numpy.typing import ArrayLike

from legid.signals._checks import as_channels, check_finite, check_length, check_rate
from legid.signals.settings import Derivatives, FilterSettings, FloatArray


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
    check_length(a.shape[0], settings.min_samples(rate))
    value, first, second = settings.derivatives(a, rate, (0, 1, 2))
    if was_1d:
        value, first, second = value[:, 0], first[:, 0], second[:, 0]
    return Derivatives(value=value, first=first, second=second)


def smooth(x: ArrayLike, rate_hz: float, settings: FilterSettings) -> FloatArray:
    """The same filter as :func:`differentiate`, derivative order 0; output shaped like ``x``."""
    a, was_1d = as_channels(x)
    rate = check_rate(rate_hz)
    check_finite(a)
    check_length(a.shape[0], settings.min_samples(rate))
    (value,) = settings.derivatives(a, rate, (0,))
    return value[:, 0] if was_1d else value
