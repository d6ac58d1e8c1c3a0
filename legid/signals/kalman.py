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
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from legid.errors import SignalError
from legid.signals.filter import FilterKind, check_trim

FloatArray = NDArray[np.float64]
KalmanModel = Literal["ca", "cj"]
KALMAN_MODELS: tuple[KalmanModel, ...] = ("ca", "cj")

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


# Default edge trim of the smoother, in periods of its cutoff frequency: near the edges the
# smoother only sees one side of the data and the q̈ error grows (25× the interior level one
# period in, constant-jerk model); it is back to the interior level after 2.5–3 periods
# (constant acceleration: 2). Measured by benchmarks/bench_differentiation.py.
TRIM_CUTOFF_PERIODS = 3.0
#: Relative size below which the smoother's impulse response counts as zero (:meth:`reach_s`).
INFLUENCE_RTOL = 1e-12
#: Fewest samples a smoother run accepts beyond twice its state size.
MIN_SAMPLES = 8
DEFAULT_MODEL: KalmanModel = "cj"


@dataclass(frozen=True)
class KalmanSettings:
    """A Kalman filter + RTS smoother on a chain of integrators
    (:class:`legid.signals.filter.Filter`).

    Attributes:
        process_noise: continuous white-noise spectral density q of the highest state's
            derivative [unit²/s^(2·n_states−1)].
        measurement_noise: measurement noise standard deviation r [unit]. The smoother's gains,
            hence its response, depend only on q / (r²·dt).
        model: ``"ca"`` (constant acceleration, white jerk, 3 states) or ``"cj"`` (constant
            jerk, white snap, 4 states).
        trim_s: samples within this time [s] of either edge are dropped by ``condition``;
            None: :data:`TRIM_CUTOFF_PERIODS` periods of the cutoff.
        bandwidth_hz: the signal bandwidth the settings were chosen for (informational).
    """

    process_noise: float
    measurement_noise: float
    model: KalmanModel = DEFAULT_MODEL
    trim_s: float | None = None
    bandwidth_hz: float | None = None

    kind: ClassVar[FilterKind] = "kalman"
    #: κ = cutoff / band of the bandwidth rule (docs/signals.md).
    cutoff_factor: ClassVar[float] = 3.0

    def __post_init__(self) -> None:
        if self.model not in KALMAN_MODELS:
            raise SignalError(
                f"Kalman model must be one of {', '.join(KALMAN_MODELS)}, got {self.model!r}"
            )
        for name in ("process_noise", "measurement_noise"):
            value = getattr(self, name)
            if not isinstance(value, float | int) or not value > 0.0 or not math.isfinite(value):
                raise SignalError(
                    f"Kalman settings need a finite {name} > 0, got {value!r}; set it or let "
                    "the bandwidth rule choose it"
                )
        check_trim(self.trim_s)

    @classmethod
    def for_cutoff(cls, cutoff_hz_: float, rate_hz: float, *, noise_std: float,
                   bandwidth_hz: float, model: KalmanModel = DEFAULT_MODEL) -> KalmanSettings:
        """The process noise that puts the −6 dB point at ``cutoff_hz_``, with ``noise_std``
        [unit] as the measurement noise (the gains depend only on the cutoff)."""
        n = 3 if model == "ca" else 4
        r = float(noise_std) if noise_std > 0.0 else 1.0
        q = process_noise_for_cutoff(n, cutoff_hz_, r, 1.0 / rate_hz)
        return cls(process_noise=q, measurement_noise=r, model=model,
                   bandwidth_hz=float(bandwidth_hz))

    @property
    def n_states(self) -> int:
        """State dimension: 3 for ``"ca"``, 4 for ``"cj"``."""
        return 3 if self.model == "ca" else 4

    def derivatives(self, x: FloatArray, rate_hz: float, orders: tuple[int, ...]
                    ) -> tuple[FloatArray, ...]:
        """The ``orders``-th derivatives of ``x`` (N, C): smoothed states 0, 1 and 2."""
        states = smooth_shared(x, 1.0 / rate_hz, self.n_states, self.process_noise,
                               self.measurement_noise)
        return tuple(np.ascontiguousarray(states[:, d, :]) for d in orders)

    def min_samples(self, rate_hz: float) -> int:
        """A few samples beyond the state size."""
        return max(MIN_SAMPLES, 2 * self.n_states)

    def cutoff_hz(self, rate_hz: float) -> float:
        """−6 dB frequency [Hz] of the steady-state smoother."""
        return cutoff_hz(self.n_states, self.process_noise, self.measurement_noise,
                         1.0 / rate_hz)

    def trim_samples(self, rate_hz: float) -> int:
        """``trim_s``, else :data:`TRIM_CUTOFF_PERIODS` periods of the cutoff."""
        if self.trim_s is not None:
            return math.ceil(self.trim_s * rate_hz - 1e-9)
        return math.ceil(TRIM_CUTOFF_PERIODS * rate_hz / self.cutoff_hz(rate_hz))

    def support_s(self) -> float:
        """One period of the band the settings follow [s] (0.02 s when it is unknown)."""
        return 1.0 / self.bandwidth_hz if self.bandwidth_hz else 0.02

    def reach_s(self, rate_hz: float) -> float:
        """Where the impulse response of value and derivatives falls below
        :data:`INFLUENCE_RTOL` of its peak, plus one sample [s]."""
        half = int(min(2_000_000, max(1000, 40 * rate_hz / self.cutoff_hz(rate_hz))))
        impulse = np.zeros((2 * half + 1, 1))
        impulse[half] = 1.0
        reach = 0
        for response in self.derivatives(impulse, rate_hz, (0, 1, 2)):
            r = np.abs(response[:, 0])
            big = np.flatnonzero(r > INFLUENCE_RTOL * np.max(r))
            reach = max(reach, int(np.max(np.abs(big - half))))
        return (reach + 1) / rate_hz

    def describe(self) -> str:
        return f"kalman ({self.model} model)"

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.kind, "model": self.model, "process_noise": self.process_noise,
                "measurement_noise": self.measurement_noise, "trim_s": self.trim_s,
                "bandwidth_hz": self.bandwidth_hz}
