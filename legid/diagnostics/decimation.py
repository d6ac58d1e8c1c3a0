"""Which samples of a long series the ``.rrd`` keeps: the viewer draws a few hundred points
per plot, so by default every series is thinned to at most :data:`DISPLAY_RATE_HZ` (the robot's
animation to :data:`ANIMATION_RATE_HZ`); ``full_rate`` keeps every sample.

The rule depends on the stamps only: time since the log's first joint stamp is cut into bins
of 1/rate, and a sample is kept when it is the first of its bin (actual values, no averaging).
At 1 kHz that is every 10th sample. Because a sample's fate depends on its own stamp and the
one before it, a log written whole and one written block by block (``--stream``) keep the same
samples. What is lost is detail finer than 10 ms, such as single-sample spikes between kept
samples; the analysis itself (estimates, held-out errors) always uses every sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: Highest sample rate of a decimated series [Hz].
DISPLAY_RATE_HZ = 100.0
#: Highest rate of the robot's animation [Hz]: video's 25 frames per second; every frame is a
#: whole transform per joint (at 100 Hz the animation was a third of a short log's file).
ANIMATION_RATE_HZ = 25.0

IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class Display:
    """How the ``.rrd`` thins its series.

    Attributes:
        t0_ns: the log's first joint stamp [ns] (bins count from it).
        full_rate: keep every sample.
    """

    t0_ns: int
    full_rate: bool = False

    def rows(self, t_ns: NDArray[np.int64], *, window: tuple[int | None, int | None] = (None, None),
             rate_hz: float = DISPLAY_RATE_HZ) -> IntArray:
        """Indices of the samples of a series stamped ``t_ns`` [ns] to log: those inside
        ``window`` ([start, stop) stamps; None: unbounded) that are the first of their 1/rate
        bin (every one with ``full_rate``). Sample 0 of ``t_ns`` counts as the first of its bin:
        pass the series from the log's start, or from before ``window``."""
        t = np.asarray(t_ns, dtype=np.int64)
        inside = np.ones(t.shape[0], dtype=bool)
        start, stop = window
        if start is not None:
            inside &= t >= start
        if stop is not None:
            inside &= t < stop
        if not self.full_rate and t.shape[0] > 1:
            period_ns = max(1, round(1e9 / rate_hz))
            bins = (t - self.t0_ns) // period_ns
            first = np.ones(t.shape[0], dtype=bool)
            first[1:] = bins[1:] != bins[:-1]
            inside &= first
        return np.flatnonzero(inside)


def display_rows(t_ns: NDArray[np.int64], *, t0_ns: int, full_rate: bool,
                 rate_hz: float = DISPLAY_RATE_HZ) -> IntArray:
    """:meth:`Display.rows` of a whole series."""
    return Display(t0_ns, full_rate).rows(t_ns, rate_hz=rate_hz)


__all__ = ["ANIMATION_RATE_HZ", "DISPLAY_RATE_HZ", "Display", "display_rows"]
