"""Resampling a stamped signal onto another clock (e.g. the IMU onto the joint clock)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline

from legid.errors import SignalError
from legid.signals._checks import as_channels, check_finite
from legid.signals.settings import FloatArray


def resample(
    t_src_ns: ArrayLike,
    x_src: ArrayLike,
    t_dst_ns: ArrayLike,
    *,
    kind: Literal["cubic", "linear"] = "cubic",
) -> FloatArray:
    """Interpolate ``x_src`` (M,) or (M, C) stamped ``t_src_ns`` (M,) [ns] at ``t_dst_ns`` (N,).

    ``kind="cubic"`` is a not-a-knot cubic spline (error O(h⁴) on smooth signals; it keeps the
    derivatives that follow continuous), ``"linear"`` a piecewise-linear interpolation. The
    destination stamps must lie inside the source's span: no extrapolation.

    Returns:
        (N,) or (N, C) float64, shaped like ``x_src`` with the time axis replaced.
    """
    t_src = np.asarray(t_src_ns, dtype=np.int64)
    t_dst = np.asarray(t_dst_ns, dtype=np.int64)
    x, was_1d = as_channels(x_src, "resampled signal")
    if t_src.ndim != 1 or t_src.shape[0] != x.shape[0]:
        raise SignalError(
            f"source stamps must be (M,) matching the signal's {x.shape[0]} samples, got "
            f"shape {t_src.shape}"
        )
    if t_src.shape[0] < 2:
        raise SignalError(f"resampling needs at least 2 source samples, found {t_src.shape[0]}")
    check_finite(x, "resampled signal")
    steps = np.diff(t_src)
    if (steps <= 0).any():
        i = int(np.flatnonzero(steps <= 0)[0])
        raise SignalError(
            f"source stamps must increase strictly, found {t_src[i]} ns then {t_src[i + 1]} ns "
            f"at sample {i}; sort and de-duplicate the stamps first"
        )
    if t_dst.size and (t_dst.min() < t_src[0] or t_dst.max() > t_src[-1]):
        raise SignalError(
            f"destination stamps [{t_dst.min()}, {t_dst.max()}] ns leave the source span "
            f"[{t_src[0]}, {t_src[-1]}] ns; trim the destination clock to the overlap"
        )
    # Seconds relative to the first source stamp: float64 keeps sub-ns resolution there.
    ts = (t_src - t_src[0]).astype(np.float64) * 1e-9
    td = (t_dst - t_src[0]).astype(np.float64) * 1e-9
    if kind == "cubic" and t_src.shape[0] >= 4:
        out = np.asarray(CubicSpline(ts, x, axis=0)(td), dtype=np.float64)
    elif kind in ("cubic", "linear"):
        out = np.stack([np.interp(td, ts, x[:, c]) for c in range(x.shape[1])], axis=1)
    else:
        raise SignalError(f"resampling kind must be 'cubic' or 'linear', got {kind!r}")
    return out[:, 0] if was_1d else out
