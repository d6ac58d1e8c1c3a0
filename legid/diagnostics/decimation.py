"""Which samples of a long series the ``.rrd`` keeps: the viewer draws a few hundred points
per plot, so by default every series is thinned to at most :data:`DISPLAY_RATE_HZ` (every k-th
sample, actual values, no averaging); ``full_rate`` keeps every sample.

At 1 kHz this makes the file ~10× smaller (0.4 MB instead of 3.7 MB per second of a 16-joint
log, ``benchmarks/bench_rrd.py``); what is lost is detail finer than 10 ms, such as single-sample
spikes between kept samples. The analysis itself (estimates, held-out errors) always uses
every sample.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Highest sample rate of a decimated series [Hz].
DISPLAY_RATE_HZ = 100.0


def display_rows(t_s: NDArray[np.float64] | NDArray[np.int64], *, full_rate: bool,
                 scale: float = 1.0) -> slice:
    """Every k-th sample of a series stamped ``t_s`` (times in units of ``scale`` seconds),
    so that the rate stays at most :data:`DISPLAY_RATE_HZ` (all samples with ``full_rate``)."""
    n = int(np.shape(t_s)[0])
    if full_rate or n < 2:
        return slice(None)
    span_s = float(t_s[-1] - t_s[0]) * scale
    if not span_s > 0:
        return slice(None)
    rate_hz = (n - 1) / span_s
    return slice(None, None, max(1, int(rate_hz // DISPLAY_RATE_HZ)))


__all__ = ["DISPLAY_RATE_HZ", "display_rows"]
