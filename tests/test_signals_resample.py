"""Resampling onto another clock, against analytic functions and interpolation error bounds."""

from __future__ import annotations

import numpy as np
import pytest

from legid.errors import SignalError
from legid.signals import resample

F_HZ = 3.0
W = 2 * np.pi * F_HZ


def test_cubic_and_linear_meet_their_error_bounds() -> None:
    h_ns = 2_000_000  # 500 Hz source
    t_src = np.arange(1000, dtype=np.int64) * h_ns
    t_dst = np.arange(300_000, int(t_src[-1]), 1_000_000, dtype=np.int64)  # 1 kHz, offset
    x = np.stack([np.sin(W * t_src * 1e-9), np.cos(W * t_src * 1e-9)], axis=1)
    ref = np.stack([np.sin(W * t_dst * 1e-9), np.cos(W * t_dst * 1e-9)], axis=1)
    h = h_ns * 1e-9
    # Cubic spline: |e| <= 5/384 · h⁴ · max|x⁗| (Hall & Meyer 1976); interior, away from the
    # not-a-knot ends, where the bound is approached only by a factor of a few.
    cubic = resample(t_src, x, t_dst)
    inner = slice(50, -50)
    assert np.abs(cubic - ref)[inner].max() <= 5 / 384 * h**4 * W**4
    # Linear: |e| <= h²/8 · max|x″|.
    linear = resample(t_src, x, t_dst, kind="linear")
    assert np.abs(linear - ref).max() <= h**2 / 8 * W**2
    assert resample(t_src, x[:, 0], t_dst).shape == (t_dst.shape[0],)


def test_resample_refuses_what_it_cannot_interpolate() -> None:
    t = np.arange(10, dtype=np.int64) * 1000
    x = np.arange(10.0)
    with pytest.raises(SignalError, match="increase strictly"):
        resample(t[::-1], x, t[2:4])
    with pytest.raises(SignalError, match="source span"):
        resample(t, x, np.array([t[-1] + 1]))
    bad = x.copy()
    bad[4] = np.nan
    with pytest.raises(SignalError, match="NaN"):
        resample(t, bad, t[2:4])
    with pytest.raises(SignalError, match="matching"):
        resample(t[:5], x, t[2:4])
