"""Filter settings and the derivatives a filter returns.

A :class:`FilterSettings` fully determines one linear, zero-phase filter: Savitzky–Golay
(``window_s``, ``polyorder``) or a Kalman/RTS smoother (``model``, ``process_noise``,
``measurement_noise``). The same settings applied to positions, torques and IMU signals give the
same frequency response on every channel (parallel filtering).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from legid.errors import SignalError
from legid.signals import kalman, savgol

FloatArray = NDArray[np.float64]
Method = Literal["savgol", "kalman"]
KalmanModel = Literal["ca", "cj"]

METHODS: tuple[str, ...] = ("savgol", "kalman")
KALMAN_MODELS: tuple[str, ...] = ("ca", "cj")

# Default edge trim of the Kalman/RTS smoother, in periods of its cutoff frequency: near the
# edges the smoother only sees one side of the data and the q̈ error grows (25× the interior
# level one period in, constant-jerk model); it is back to the interior level after 2.5–3
# periods (constant acceleration: 2). Measured by benchmarks/bench_differentiation.py.
KALMAN_TRIM_CUTOFF_PERIODS = 3.0


@dataclass(frozen=True)
class FilterSettings:
    """One zero-phase filter, for ``differentiate`` and ``smooth``.

    Attributes:
        method: ``"savgol"`` or ``"kalman"``.
        window_s: Savitzky–Golay window length [s] (rounded to an odd number of samples).
        polyorder: Savitzky–Golay polynomial order (>= 2 for a second derivative).
        model: Kalman state model, ``"ca"`` (constant acceleration, white jerk, 3 states) or
            ``"cj"`` (constant jerk, white snap, 4 states).
        process_noise: Kalman continuous white-noise spectral density q of the highest state's
            derivative [unit²/s^(2·n_states−1)].
        measurement_noise: Kalman measurement noise standard deviation r [unit]. The smoother's
            gains, hence its response, depend only on q / (r²·dt).
        trim_s: samples within this time [s] of either edge are dropped by ``condition``;
            None means the method's default (half a window, or one cutoff period).
        bandwidth_hz: the signal bandwidth the settings were chosen for (informational).
    """

    method: Method
    window_s: float | None = None
    polyorder: int = 7
    model: KalmanModel = "cj"
    process_noise: float | None = None
    measurement_noise: float | None = None
    trim_s: float | None = None
    bandwidth_hz: float | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise SignalError(
                f"filter method must be one of {METHODS}, got {self.method!r}; pick one of them"
            )
        if self.method == "savgol":
            if self.window_s is None or not self.window_s > 0.0:
                raise SignalError(
                    f"Savitzky–Golay needs window_s > 0 [s], got {self.window_s!r}; "
                    "set it or use choose_settings()"
                )
            if self.polyorder < 2:
                raise SignalError(
                    f"Savitzky–Golay polyorder must be >= 2 for a second derivative, got "
                    f"{self.polyorder}; use 3 to 7"
                )
        else:
            if self.model not in KALMAN_MODELS:
                raise SignalError(
                    f"Kalman model must be one of {KALMAN_MODELS}, got {self.model!r}"
                )
            for name in ("process_noise", "measurement_noise"):
                value = getattr(self, name)
                if value is None or not value > 0.0 or not math.isfinite(value):
                    raise SignalError(
                        f"Kalman settings need a finite {name} > 0, got {value!r}; "
                        "set it or use choose_settings()"
                    )
        if self.trim_s is not None and not self.trim_s >= 0.0:
            raise SignalError(f"trim_s must be >= 0 [s], got {self.trim_s!r}")

    @property
    def n_states(self) -> int:
        """Kalman state dimension: 3 for ``"ca"``, 4 for ``"cj"``."""
        return 3 if self.model == "ca" else 4

    def window_samples(self, rate_hz: float) -> int:
        """Savitzky–Golay window length in samples (odd, > polyorder) at ``rate_hz``."""
        if self.window_s is None:
            raise SignalError("window_samples() applies to Savitzky–Golay settings only")
        return savgol.window_samples(self.window_s, rate_hz, self.polyorder)

    def cutoff_hz(self, rate_hz: float) -> float:
        """Frequency [Hz] at which the smoothing response falls to one half (−6 dB)."""
        if self.method == "savgol":
            return savgol.cutoff_hz(self.window_samples(rate_hz), self.polyorder, rate_hz)
        assert self.process_noise is not None and self.measurement_noise is not None
        return kalman.cutoff_hz(
            self.n_states, self.process_noise, self.measurement_noise, 1.0 / rate_hz
        )

    def trim_samples(self, rate_hz: float) -> int:
        """Samples dropped at each edge by ``condition`` at ``rate_hz``."""
        if self.trim_s is not None:
            return math.ceil(self.trim_s * rate_hz - 1e-9)
        if self.method == "savgol":
            return self.window_samples(rate_hz) // 2
        return math.ceil(KALMAN_TRIM_CUTOFF_PERIODS * rate_hz / self.cutoff_hz(rate_hz))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON reports."""
        return asdict(self)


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
