"""Finite Fourier series per joint (Swevers et al. 1997) that start and end at rest.

``q_j(t) = q0_j + Σ_l [a_jl sin(l ω t) − b_jl cos(l ω t)] / (l ω)``, l = 1..L, ω = 2π f. The
series is periodic with period 1/f; with ``Σ_l a_jl = 0`` (q̇(0) = 0) and ``Σ_l l b_jl = 0``
(q̈(0) = 0) it is at rest at t = 0 and at every whole period. :class:`RestingFourier` maps a free
vector x onto coefficients that meet both constraints exactly (a_j1 and b_j1 are solved from the
others), so an optimizer sees no equality constraint; q, q̇ and q̈ are linear in x.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FourierSeries:
    """A finite Fourier series per joint.

    Attributes:
        q0: (J,) offset [rad]; a, b: (J, L) coefficients [rad/s]; frequency_hz: f [Hz].
    """

    q0: FloatArray
    a: FloatArray
    b: FloatArray
    frequency_hz: float

    @property
    def period_s(self) -> float:
        """1 / f [s]."""
        return 1.0 / self.frequency_hz

    def evaluate(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(T, J) q [rad], q̇ [rad/s], q̈ [rad/s²] at the times ``t_s`` (T,) [s]."""
        s, c, w = _basis(np.asarray(t_s, dtype=np.float64), self.frequency_hz, self.a.shape[1])
        q = self.q0 + (s / w) @ self.a.T - (c / w) @ self.b.T
        dq = c @ self.a.T + s @ self.b.T
        ddq = -(s * w) @ self.a.T + (c * w) @ self.b.T
        return q, dq, ddq

    def describe(self) -> dict[str, Any]:
        """JSON-ready coefficients."""
        return {
            "formula": "q = q0 + sum_l (a_l sin(l w t) - b_l cos(l w t)) / (l w), w = 2 pi f",
            "frequency_hz": self.frequency_hz,
            "q0": self.q0.tolist(),
            "a": self.a.tolist(),
            "b": self.b.tolist(),
        }


def _basis(t: FloatArray, frequency_hz: float, harmonics: int
           ) -> tuple[FloatArray, FloatArray, FloatArray]:
    w = 2.0 * np.pi * frequency_hz * np.arange(1, harmonics + 1)
    angle = np.outer(t, w)
    return np.asarray(np.sin(angle)), np.asarray(np.cos(angle)), np.asarray(w, dtype=np.float64)


class RestingFourier:
    """The linear map x -> coefficients of series at rest at t = 0 (and every period).

    x holds, per joint, ``[q0, a_2..a_L, b_2..b_L]`` (2L − 1 values); ``a_1 = −Σ a_l`` and
    ``b_1 = −Σ l b_l`` over l ≥ 2. With L = 1 a joint can only stand still at q0.
    """

    def __init__(self, n_joints: int, harmonics: int, frequency_hz: float) -> None:
        if harmonics < 1 or not frequency_hz > 0:
            raise ValueError(f"need harmonics >= 1 and f > 0, got {harmonics}, {frequency_hz}")
        self.n_joints = n_joints
        self.harmonics = harmonics
        self.frequency_hz = float(frequency_hz)
        self.per_joint = 2 * harmonics - 1

    @property
    def size(self) -> int:
        """Length of x."""
        return self.n_joints * self.per_joint

    def series(self, x: FloatArray) -> FourierSeries:
        """The series of the free vector ``x`` (size,)."""
        L = self.harmonics
        m = np.asarray(x, dtype=np.float64).reshape(self.n_joints, self.per_joint)
        q0 = m[:, 0].copy()
        a = np.zeros((self.n_joints, L))
        b = np.zeros((self.n_joints, L))
        a[:, 1:] = m[:, 1:L]
        b[:, 1:] = m[:, L:]
        a[:, 0] = -a[:, 1:].sum(axis=1)
        b[:, 0] = -(b[:, 1:] @ np.arange(2, L + 1, dtype=np.float64))
        return FourierSeries(q0, a, b, self.frequency_hz)

    def free(self, series: FourierSeries) -> FloatArray:
        """x of a series that meets the rest constraints (inverse of :meth:`series`)."""
        return np.concatenate([series.q0[:, None], series.a[:, 1:], series.b[:, 1:]],
                              axis=1).ravel()

    def linear_maps(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Matrices (T, J, size) P, V, A with q = P x, q̇ = V x, q̈ = A x at ``t_s`` (T,)."""
        eye = np.eye(self.size)
        cols = [self.series(eye[i]).evaluate(t_s) for i in range(self.size)]
        zero = self.series(np.zeros(self.size)).evaluate(t_s)
        P, V, A = (np.stack([c[k] - zero[k] for c in cols], axis=-1) for k in range(3))
        return P, V, A


def random_start(
    fourier: RestingFourier,
    centre: FloatArray,
    reach: FloatArray,
    rng: np.random.Generator,
) -> FloatArray:
    """A random x whose excursion about ``centre`` (J,) [rad] is ``reach`` (J,) [rad] per joint.

    Coefficients fall as 1/l with the harmonic; the excursion is measured on a fine grid of one
    period and scaled to ``reach`` (the offset is set so that the motion is centred).
    """
    J, L = fourier.n_joints, fourier.harmonics
    x = np.zeros((J, fourier.per_joint))
    decay = 1.0 / np.arange(2, L + 1)
    x[:, 1:L] = rng.normal(size=(J, L - 1)) * decay
    x[:, L:] = rng.normal(size=(J, L - 1)) * decay
    return scaled_to_reach(fourier, x, centre, reach)


def scaled_to_reach(fourier: RestingFourier, x: FloatArray, centre: FloatArray,
                    reach: FloatArray) -> FloatArray:
    """The coefficients ``x`` (J, per_joint) scaled so that each joint's excursion about
    ``centre`` (J,) [rad] is ``reach`` (J,) [rad], measured on a fine grid of one period (the
    offset set so that the motion is centred); flattened."""
    x = np.array(x, dtype=np.float64)
    t = np.linspace(0.0, 1.0 / fourier.frequency_hz, 512, endpoint=False)
    q, _, _ = fourier.series(x.ravel()).evaluate(t)
    mid = 0.5 * (q.max(axis=0) + q.min(axis=0))
    half = np.maximum(0.5 * (q.max(axis=0) - q.min(axis=0)), 1e-12)
    scale = reach / half
    x[:, 1:] *= scale[:, None]
    x[:, 0] = centre - mid * scale
    return np.asarray(x.ravel())
