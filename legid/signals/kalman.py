"""Kalman filter + Rauch–Tung–Striebel smoother on a chain-of-integrators model.

The state of each channel is ``[x, ẋ, ẍ]`` (``"ca"``, white jerk) or ``[x, ẋ, ẍ, x⃛]``
(``"cj"``, white snap); only ``x`` is measured. The forward filter followed by the RTS backward
pass is a zero-phase smoother. Its steady-state response is the Wiener smoother
``1 / (1 + (ω/ω_c)^(2n))`` with ``ω_c^(2n) = q / (r²·dt)`` (n states, q the continuous
process-noise spectral density, r the measurement noise std, dt the period).

Since every channel shares the model and the (data-independent) gains, :func:`smooth_shared`
runs one covariance recursion and propagates a ``(n, C)`` state for all channels at once.
:func:`smooth_filterpy` is the per-channel reference built on filterpy's ``batch_filter`` and
``rts_smoother``; filterpy is imported here only.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

# Prior standard deviation of state i: P0_SCALE · r · ω_c^i, i.e. the derivatives of a signal
# 1e4 times larger than the measurement noise at the cutoff frequency: diffuse in practice.
P0_SCALE = 1.0e4


def transition(n: int, dt: float) -> FloatArray:
    """(n, n) state transition of an n-fold integrator over ``dt`` [s]."""
    f = np.zeros((n, n))
    for i in range(n):
        for j in range(i, n):
            f[i, j] = dt ** (j - i) / math.factorial(j - i)
    return f


def process_covariance(n: int, dt: float, q: float) -> FloatArray:
    """(n, n) discrete process covariance, white noise of density ``q`` on the n-th derivative."""
    out = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            p = 2 * n - 1 - i - j
            out[i, j] = (
                q * dt**p / (math.factorial(n - 1 - i) * math.factorial(n - 1 - j) * p)
            )
    return out


def cutoff_hz(n: int, q: float, r: float, dt: float) -> float:
    """−6 dB frequency [Hz] of the steady-state smoother, ``(q / (r²·dt))^(1/2n) / 2π``."""
    return float((q / (r * r * dt)) ** (1.0 / (2 * n)) / (2.0 * math.pi))


def process_noise_for_cutoff(n: int, cutoff_hz_: float, r: float, dt: float) -> float:
    """Process noise density q [unit²/s^(2n−1)] that puts the −6 dB point at ``cutoff_hz_``."""
    return float(r * r * dt * (2.0 * math.pi * cutoff_hz_) ** (2 * n))


def initial_covariance(n: int, q: float, r: float, dt: float) -> FloatArray:
    """(n, n) diagonal prior covariance, diffuse relative to the noise (see ``P0_SCALE``)."""
    w = 2.0 * math.pi * cutoff_hz(n, q, r, dt)
    return np.diag([(P0_SCALE * r * w**i) ** 2 for i in range(n)])


def smooth_shared(z: FloatArray, dt: float, n: int, q: float, r: float) -> FloatArray:
    """RTS-smoothed states of every channel of ``z`` (N, C); returns (N, n, C).

    One gain recursion for all channels (the gains do not depend on the data). The prior mean
    is ``[z[0], 0, ...]`` with :func:`initial_covariance`; filter order is predict, then
    update, as filterpy's ``batch_filter``. Joseph-form covariance update.
    """
    n_samples, n_channels = z.shape
    f = transition(n, dt)
    ft = f.T
    qd = process_covariance(n, dt, q)
    rr = r * r
    eye = np.eye(n)
    p = initial_covariance(n, q, r, dt)
    x = np.zeros((n, n_channels))
    x[0] = z[0]
    xf = np.empty((n_samples, n, n_channels))
    pf = np.empty((n_samples, n, n))
    pp = np.empty((n_samples, n, n))
    for k in range(n_samples):
        x = f @ x
        p = f @ p @ ft + qd
        pp[k] = p
        gain = p[:, 0] / (p[0, 0] + rr)
        x = x + np.outer(gain, z[k] - x[0])
        ikh = eye.copy()
        ikh[:, 0] -= gain
        p = ikh @ p @ ikh.T + rr * np.outer(gain, gain)
        xf[k] = x
        pf[k] = p
    # Smoother gains for all steps at once: G_k = Pf_k Fᵀ Pp_{k+1}⁻¹ (Pp symmetric).
    g = np.linalg.solve(pp[1:], (pf[:-1] @ ft).transpose(0, 2, 1)).transpose(0, 2, 1)
    xs = xf
    for k in range(n_samples - 2, -1, -1):
        xs[k] = xf[k] + g[k] @ (xs[k + 1] - f @ xf[k])
    return xs


def smooth_filterpy(z: FloatArray, dt: float, n: int, q: float, r: float) -> FloatArray:
    """Reference: filterpy ``batch_filter`` + ``rts_smoother`` per channel; returns (N, n, C)."""
    from filterpy.kalman import KalmanFilter

    n_samples, n_channels = z.shape
    out = np.empty((n_samples, n, n_channels))
    for c in range(n_channels):
        kf = KalmanFilter(dim_x=n, dim_z=1)
        kf.F = transition(n, dt)
        kf.Q = process_covariance(n, dt, q)
        kf.H = np.eye(1, n)
        kf.R = np.array([[r * r]])
        kf.P = initial_covariance(n, q, r, dt)
        kf.x = np.zeros((n, 1))
        kf.x[0, 0] = z[0, c]
        means, covs, _, _ = kf.batch_filter(z[:, c])
        xs, _, _, _ = kf.rts_smoother(means, covs)
        out[:, :, c] = xs[:, :, 0]
    return out
