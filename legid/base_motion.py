"""The base's motion as the IMU measures it (:class:`BaseMotion`) and the windows of the
acceleration-free forms (:func:`window_boundaries`, :func:`window_groups`)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from legid.errors import SignalError
from legid.schema import STANDARD_GRAVITY

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BaseMotion:
    """The base's motion as the IMU measures it, in the IMU frame.

    Attributes:
        angular_velocity: (N, 3) gyro ω [rad/s].
        angular_acceleration: (N, 3) ω̇ [rad/s²].
        specific_force: (N, 3) accelerometer f = Rᵀ(p̈ − g) [m/s²] (+g up at rest).
    """

    angular_velocity: FloatArray
    angular_acceleration: FloatArray
    specific_force: FloatArray

    def __post_init__(self) -> None:
        shapes = {a.shape for a in (self.angular_velocity, self.angular_acceleration,
                                    self.specific_force)}
        f = self.specific_force
        if len(shapes) != 1 or np.ndim(f) != 2 or f.shape[1] != 3:
            raise SignalError(
                f"base motion arrays must all be (N, 3); found shapes {sorted(shapes)}"
            )

    def __len__(self) -> int:
        return int(self.specific_force.shape[0])

    @classmethod
    def fixed(cls, n: int, specific_force: ArrayLike = (0.0, 0.0, STANDARD_GRAVITY)
              ) -> BaseMotion:
        """A base at rest for ``n`` samples, with a constant specific force [m/s²]."""
        f = np.broadcast_to(np.asarray(specific_force, dtype=np.float64), (n, 3)).copy()
        return cls(np.zeros((n, 3)), np.zeros((n, 3)), f)

    def take(self, index: slice | NDArray[np.intp]) -> BaseMotion:
        """The samples at ``index`` (a slice or index array)."""
        return BaseMotion(self.angular_velocity[index], self.angular_acceleration[index],
                          self.specific_force[index])


def window_boundaries(t_s: ArrayLike, window_s: float) -> NDArray[np.intp]:
    """Sample indices where acceleration-free windows start, plus the last sample.

    Window w spans samples ``b[w] .. b[w+1]`` (consecutive windows share their boundary sample),
    each at least ``window_s`` long except possibly the last.

    Args:
        t_s: (N,) sample times [s], increasing.
        window_s: window length [s], > 0.
    Returns:
        (W + 1,) boundaries, b[0] = 0 and b[-1] = N − 1.
    """
    t = np.asarray(t_s, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise SignalError(f"expected at least 2 sample times, found shape {t.shape}")
    if not np.all(np.diff(t) > 0):
        raise SignalError("sample times must increase strictly; resample the signals first")
    if not window_s > 0:
        raise SignalError(f"window length must be > 0 s, found {window_s}")
    bounds = [0]
    while bounds[-1] < t.size - 1:
        nxt = int(np.searchsorted(t, t[bounds[-1]] + window_s * (1 - 1e-9), side="left"))
        bounds.append(min(max(nxt, bounds[-1] + 1), t.size - 1))
    return np.asarray(bounds, dtype=np.intp)


def window_groups(bounds: NDArray[np.intp], chunk: int) -> Iterator[tuple[int, int]]:
    """Consecutive runs of whole windows ``(first, last)`` (indices into ``bounds``) spanning at
    most ``chunk`` samples each (at least one window), so a chunk never cuts a window."""
    w = 0
    while w < len(bounds) - 1:
        last = w + 1
        while last < len(bounds) - 1 and bounds[last + 1] - bounds[w] <= chunk:
            last += 1
        yield w, last
        w = last
