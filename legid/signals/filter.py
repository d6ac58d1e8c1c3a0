"""What every differentiation filter offers (:class:`Filter`) and what it returns
(:class:`Derivatives`).

A filter's settings fully determine one linear, zero-phase filter. The same settings applied to
positions, torques and IMU signals give the same frequency response on every channel (parallel
filtering). The implementations are :class:`legid.signals.savgol.SavgolSettings` and
:class:`legid.signals.kalman.KalmanSettings`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from legid.errors import SignalError

FloatArray = NDArray[np.float64]
FilterKind = Literal["savgol", "kalman"]


@dataclass(frozen=True)
class Derivatives:
    """A filtered signal and its first two time derivatives, same shape as the input.

    Attributes:
        value: (N, C) filtered signal [unit].
        first: (N, C) first derivative [unit/s].
        second: (N, C) second derivative [unit/s²].
    """

    value: FloatArray
    first: FloatArray
    second: FloatArray


class Filter(Protocol):
    """One zero-phase smoothing and differentiation filter.

    Attributes:
        kind: the filter's name (``"savgol"``, ``"kalman"``).
        cutoff_factor: κ of the bandwidth rule, the cutoff over the band it follows.
        trim_s: samples within this time [s] of either edge are dropped by ``condition``;
            None: the filter's default.
        bandwidth_hz: the signal bandwidth the settings were chosen for (informational).
    """

    kind: ClassVar[FilterKind]
    cutoff_factor: ClassVar[float]

    @property
    def trim_s(self) -> float | None: ...

    @property
    def bandwidth_hz(self) -> float | None: ...

    def derivatives(self, x: FloatArray, rate_hz: float, orders: tuple[int, ...]
                    ) -> tuple[FloatArray, ...]:
        """The ``orders``-th derivatives (0, 1 or 2) of ``x`` (N, C), each (N, C)."""
        ...

    def min_samples(self, rate_hz: float) -> int:
        """Fewest samples the filter accepts at ``rate_hz``."""
        ...

    def cutoff_hz(self, rate_hz: float) -> float:
        """Frequency [Hz] at which the smoothing response falls to one half (−6 dB)."""
        ...

    def trim_samples(self, rate_hz: float) -> int:
        """Samples dropped at each edge by ``condition`` at ``rate_hz``."""
        ...

    def support_s(self) -> float:
        """Half the filter's time support [s]: how far a jump in the signal spreads (the
        margin kept around samples left out of identification)."""
        ...

    def reach_s(self, rate_hz: float) -> float:
        """How far [s] one sample moves the filter's value and derivatives (the margin a
        block of a streamed log needs so that its core is filtered as in the whole log)."""
        ...

    def describe(self) -> str:
        """One line for people, e.g. ``savgol (window 37 ms, order 7)``."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings, with ``"method"`` naming the kind."""
        ...


def check_trim(trim_s: float | None) -> None:
    """Refuse a negative or non-finite edge trim."""
    if trim_s is not None and not trim_s >= 0.0:
        raise SignalError(f"trim_s must be >= 0 [s], got {trim_s!r}")


__all__ = ["Derivatives", "Filter", "FilterKind", "FloatArray", "check_trim"]
