"""Thinning a stream of samples to a bounded set that does not depend on how it was cut.

The base-parameter structure and the body-rotation test need a few thousand samples spread over
the whole log. :class:`StrideSample` keeps every j-th item of a stream, j the smallest power of
two that keeps at most ``limit`` of the items seen so far; the kept items are the same whether
the stream arrives whole (one block) or in pieces (a streamed log). The items' values are typed
(:class:`GyroValues`, :class:`StructureValues`), each able to take a subset and concatenate.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Generic, Protocol, Self, TypeVar

import numpy as np
from numpy.typing import NDArray

from legid.regressors import BaseMotion

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Samples used to find the data's own base parameters: every j-th moving sample of the log, j
#: the smallest power of two that leaves at most twice this many (those of the identification
#: part are used). A power of two, so that a stream keeps the same samples as the whole log.
BASE_PARAMETER_SAMPLES = 4000


class Values(Protocol):
    """Per-item arrays (first axis: the item) that can be subset and concatenated."""

    def take(self, keep: BoolArray) -> Self:
        """The items where ``keep`` is True."""
        ...

    @classmethod
    def concatenate(cls, parts: Sequence[Self]) -> Self:
        """The items of ``parts``, in order."""
        ...


@dataclass(frozen=True)
class GyroValues:
    """Gyro samples: ``omega`` (K, 3) [rad/s] in the IMU frame."""

    omega: FloatArray

    def take(self, keep: BoolArray) -> GyroValues:
        return GyroValues(self.omega[keep])

    @classmethod
    def concatenate(cls, parts: Sequence[GyroValues]) -> GyroValues:
        return cls(np.concatenate([p.omega for p in parts]))


@dataclass(frozen=True)
class StructureValues:
    """What a limb's base-parameter structure (and the friction-offset test,
    ``legid.friction_offset``) is found from, at K samples.

    Attributes:
        q, dq, ddq: (K, n) the limb's joint positions [rad], velocities [rad/s] and
            accelerations [rad/s²].
        motion: the body's motion there.
        tau: (K, n) the joints' (filtered) torques [N·m].
        used: (K, n) True where joint s's row is used (its moving samples).
    """

    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    motion: BaseMotion
    tau: FloatArray
    used: BoolArray

    def take(self, keep: BoolArray) -> StructureValues:
        return StructureValues(self.q[keep], self.dq[keep], self.ddq[keep],
                               self.motion.take(np.flatnonzero(keep)), self.tau[keep],
                               self.used[keep])

    @classmethod
    def concatenate(cls, parts: Sequence[StructureValues]) -> StructureValues:
        def cat(arrays: list[FloatArray]) -> FloatArray:
            return np.concatenate(arrays)

        return cls(
            cat([p.q for p in parts]), cat([p.dq for p in parts]), cat([p.ddq for p in parts]),
            BaseMotion(cat([p.motion.angular_velocity for p in parts]),
                       cat([p.motion.angular_acceleration for p in parts]),
                       cat([p.motion.specific_force for p in parts])),
            cat([p.tau for p in parts]), np.concatenate([p.used for p in parts]),
        )


V = TypeVar("V", bound=Values)


class StrideSample(Generic[V]):
    """Every j-th item of a stream, j the smallest power of two that keeps at most ``limit``
    of the items seen so far: the same items whether the stream comes whole or in pieces.

    Items are global sample indices with their values.
    """

    def __init__(self, limit: int = 2 * BASE_PARAMETER_SAMPLES) -> None:
        self.limit = limit
        self.stride = 1
        self._seen = 0
        self._index: list[IntArray] = []
        self._ranks: list[IntArray] = []
        self._values: list[V] = []

    def add(self, index: IntArray, values: V | Callable[[IntArray], V]) -> None:
        """Offer the next items (in stream order): ``index`` (K,) and their values, or a
        function of the positions (into ``index``) of the kept items that returns their values
        (so that only those are computed)."""
        rank = self._seen + np.arange(index.shape[0])
        self._seen += index.shape[0]
        while (np.count_nonzero(rank % self.stride == 0)
               + sum(np.count_nonzero(r % self.stride == 0) for r in self._ranks)) > self.limit:
            self.stride *= 2
        for part, ranks in enumerate(self._ranks):
            thin = ranks % self.stride == 0
            self._index[part], self._ranks[part] = self._index[part][thin], ranks[thin]
            self._values[part] = self._values[part].take(thin)
        keep = rank % self.stride == 0
        kept = values(np.flatnonzero(keep)) if callable(values) else values.take(keep)
        self._index.append(index[keep])
        self._ranks.append(rank[keep])
        self._values.append(kept)

    def map_values(self, change: Callable[[V], V]) -> None:
        """Replace the kept items' values by ``change`` of them (the same items)."""
        self._values = [change(values) for values in self._values]

    @property
    def seen(self) -> int:
        """Items offered so far."""
        return self._seen

    def items(self, below: int | None = None) -> tuple[IntArray, V | None]:
        """The kept indices (those ``< below``) and their values (None when nothing was kept)."""
        if not self._index:
            return np.zeros(0, dtype=np.int64), None
        index = np.concatenate(self._index)
        values = type(self._values[0]).concatenate(self._values)
        if below is not None:
            keep = index < below
            index, values = index[keep], values.take(keep)
        return index, values


def rotation_spread(sample: StrideSample[GyroValues], n_identification: int) -> float:
    """RMS about the mean of the sampled gyro over the identification part [rad/s]."""
    _, values = sample.items(below=n_identification)
    if values is None or values.omega.shape[0] == 0:
        return 0.0
    omega = values.omega
    return float(np.sqrt(np.mean(np.sum((omega - omega.mean(axis=0)) ** 2, axis=1))))


__all__ = [
    "BASE_PARAMETER_SAMPLES",
    "GyroValues",
    "StrideSample",
    "StructureValues",
    "Values",
    "rotation_spread",
]
