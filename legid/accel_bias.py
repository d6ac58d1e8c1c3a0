"""The accelerometer's constant bias b, estimated with each limb's parameters (``accel_bias``).

The rows are affine in the specific force: ``H(f − b) = H(f) − Σ_k b_k G_k(q)`` with ``G_k``
(n, n_b) from the kinematics alone (``LimbRegressor.specific_force_rows``; the
acceleration-free rows: its windowed integral). A uniform force acts on masses and first
moments only, so ``G_k`` is zero but in the base columns led by ``m`` or ``mc_*`` (the set S,
:class:`WideColumns`). The identification accumulates the *wide* rows
``Z = [W_b | G_1[:, S] | G_2[:, S] | G_3[:, S]]`` once, and every problem solved is a column
map ``Z T`` of them (``LimbAccumulator.transformed``, exact):

- the rows with a bias b taken out, ``W_b − Σ b_k G_k``: :meth:`WideColumns.corrected`
  (b = 0: the measured rows; b = −σ e_k: an IMU-bias shift of ``legid.imu_bias``);
- the rows with nuisance columns ``−Σ_k U_kj G_k θ`` (U (3, m) the directions of b estimated),
  linearized at θ (the bilinear term ``b·θ``): :meth:`WideColumns.augmented`. Re-linearizing at
  another θ costs no pass over the log.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from legid.base_parameters import BaseParameters

FloatArray = NDArray[np.float64]

#: The standard-parameter suffixes a uniform specific force acts on.
FORCE_SUFFIXES = ("m", "mc_x", "mc_y", "mc_z")
#: Names of the nuisance columns along the IMU's axes.
BIAS_NAMES = ("accel_bias.x", "accel_bias.y", "accel_bias.z")


@dataclass(frozen=True)
class WideColumns:
    """The layout of a limb's wide rows ``[W_b | G_1[:, S] | G_2[:, S] | G_3[:, S]]``.

    Attributes:
        n_base: n_b, the base parameters.
        force: (s,) the base columns a uniform force acts on (S).
    """

    n_base: int
    force: NDArray[np.intp]

    @classmethod
    def of(cls, base: BaseParameters) -> WideColumns:
        """From the base parameters' leading standard columns."""
        leads = [base.standard_names[int(c)] for c in base.independent]
        force = [i for i, name in enumerate(leads) if name.rsplit(".", 1)[-1] in FORCE_SUFFIXES]
        return cls(len(leads), np.asarray(force, dtype=np.intp))

    @property
    def n_wide(self) -> int:
        """Columns of the wide rows, n_b + 3 s."""
        return self.n_base + 3 * self.force.size

    def widen(self, W_b: FloatArray, G: FloatArray) -> FloatArray:
        """(K, n, n_wide) wide rows of base rows ``W_b`` (K, n, n_b) and ``G`` (3, K, n, s),
        the rows' change per unit specific force along each IMU axis on the columns S."""
        return np.concatenate([W_b, *G], axis=-1)

    def _base_block(self, offset: FloatArray) -> FloatArray:
        T = np.zeros((self.n_wide, self.n_base))
        T[: self.n_base] = np.eye(self.n_base)
        s = self.force.size
        for k in range(3):
            rows = self.n_base + k * s + np.arange(s)
            T[rows, self.force] = offset[k]
        return T

    def corrected(self, bias: FloatArray) -> FloatArray:
        """(n_wide, n_b) map to the rows ``W_b − Σ_k bias_k G_k`` (bias (3,) [m/s²])."""
        return self._base_block(-np.asarray(bias, dtype=np.float64))

    def augmented(self, theta: FloatArray, directions: FloatArray,
                  bias: FloatArray | None = None) -> FloatArray:
        """(n_wide, n_b + m) map to ``[W_b − Σ bias_k G_k | −Σ_k U_kj G_k θ]``: one nuisance
        column per direction (``directions`` U (3, m), orthonormal), linearized at θ (n_b,)."""
        U = np.asarray(directions, dtype=np.float64).reshape(3, -1)
        offset = np.zeros(3) if bias is None else np.asarray(bias, dtype=np.float64)
        T = np.zeros((self.n_wide, self.n_base + U.shape[1]))
        T[:, : self.n_base] = self.corrected(offset)
        s = self.force.size
        theta_s = np.asarray(theta, dtype=np.float64)[self.force]
        for k in range(3):
            rows = self.n_base + k * s + np.arange(s)
            T[rows, self.n_base:] = -np.outer(theta_s, U[k])
        return T


@dataclass(frozen=True)
class BiasEstimate:
    """What one limb's analysis did with the accelerometer's constant bias (IMU axes).

    Attributes:
        mode: the option (``"auto"``, ``"on"``, ``"off"``).
        form: the rows b was estimated from (``"inverse_dynamics"``, ``"acceleration_free"``).
        estimated: (m,) count of directions estimated; 0: the σ-shift propagation alone.
        value: (3,) b̂ [m/s²] (zero along the directions not estimated).
        covariance: (3, 3) of b̂ [m²/s⁴], within the estimated directions.
        sigma: the metadata's (or option's) 1σ per axis [m/s²], None when not known.
        free_std: (3,) the standard error of each eigen-direction of the fully augmented
            problem [m/s²] (the choice's evidence), ascending.
        reason: one line for the header and the JSON.
    """

    mode: str
    form: str
    estimated: int
    value: FloatArray
    covariance: FloatArray
    sigma: float | None
    free_std: FloatArray
    reason: str
    directions: FloatArray = field(default_factory=lambda: np.zeros((3, 0)))

    @property
    def std(self) -> FloatArray:
        """(3,) standard errors of b̂ per axis [m/s²]."""
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready content."""
        return {
            "mode": self.mode, "form": self.form, "estimated_directions": self.estimated,
            "value_m_s2": [float(v) for v in self.value],
            "std_m_s2": [float(v) for v in self.std],
            "prior_std_m_s2": self.sigma,
            "free_std_m_s2": [float(v) for v in self.free_std],
            "reason": self.reason,
        }

    def describe(self) -> str:
        """``b̂ = (…) ± (…) m/s²`` or why not."""
        if not self.estimated:
            return f"accelerometer bias not estimated ({self.reason})"
        value = ", ".join(f"{v:+.4f}" for v in self.value)
        std = ", ".join(f"{v:.4f}" for v in self.std)
        return f"accelerometer bias ({value}) ± ({std}) m/s² ({self.reason})"


__all__ = ["BIAS_NAMES", "FORCE_SUFFIXES", "BiasEstimate", "WideColumns"]
