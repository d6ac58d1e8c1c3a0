"""A motion for tests of the excitation's criterion and predictions."""

from __future__ import annotations

import numpy as np


def smooth_motion() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, q, q̇, q̈) of 6 s of paper16 LF at 1 kHz, every joint moving one way (no reversal:
    the Coulomb columns stay smooth) at varied speed; t (N,) [s], the others (N, 4)."""
    t = np.arange(6000) / 1000.0
    v = np.array([0.3, -0.35, 0.4, -0.3])
    w = np.array([2.5, 3.1, 1.7, 2.2])
    q = v * t[:, None] + 0.04 * np.sin(w * t[:, None] + np.arange(4)) \
        + 0.015 * np.sin(2.7 * w * t[:, None]) + np.array([-0.9, 0.9, -0.3, 0.0])
    dq = v + 0.04 * w * np.cos(w * t[:, None] + np.arange(4)) \
        + 0.015 * 2.7 * w * np.cos(2.7 * w * t[:, None])
    ddq = -0.04 * w**2 * np.sin(w * t[:, None] + np.arange(4)) \
        - 0.015 * (2.7 * w) ** 2 * np.sin(2.7 * w * t[:, None])
    return t, q, dq, ddq
