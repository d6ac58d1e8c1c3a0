"""Input checks shared by the signal functions; each failure is a one-line SignalError."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from legid.errors import SignalError

FloatArray = NDArray[np.float64]


def as_channels(x: ArrayLike, name: str = "signal") -> tuple[FloatArray, bool]:
    """``x`` as a float64 (N, C) array, and whether it was given as (N,)."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        return a[:, None], True
    if a.ndim != 2:
        raise SignalError(
            f"{name} must be (N,) or (N, C) with time first, got shape {a.shape}; reshape it"
        )
    return a, False


def check_rate(rate_hz: float) -> float:
    """``rate_hz`` as a finite positive float."""
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError) as err:
        raise SignalError(f"sample rate must be a number [Hz], got {rate_hz!r}") from err
    if not math.isfinite(rate) or rate <= 0.0:
        raise SignalError(
            f"sample rate must be finite and > 0 [Hz], got {rate_hz!r}; check the stamps"
        )
    return rate


def check_finite(x: FloatArray, name: str = "signal") -> None:
    """Refuse NaN or infinite samples, saying how many and where the first one is."""
    bad = ~np.isfinite(x)
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=tuple(range(1, x.ndim))))
        raise SignalError(
            f"{name} has {int(bad.sum())} NaN/inf value(s), first at sample {int(rows[0])}; "
            "drop or repair those samples before filtering"
        )


def check_length(n: int, needed: int, name: str = "signal") -> None:
    """Refuse a signal shorter than ``needed`` samples."""
    if n < needed:
        raise SignalError(
            f"{name} has {n} samples, the filter needs at least {needed}; use a longer "
            "recording or a shorter filter window"
        )
