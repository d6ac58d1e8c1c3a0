"""Joint excitations: torque sinusoids (paper Table II), torque multisines, Fourier trajectories,
and sampled trajectories from a file (``legid-excite``'s CSV or MCAP).

A *torque* excitation gives the motor torque τ(t) directly (the paper's way: no trajectory, no
controller). A *trajectory* excitation gives q_d(t), q̇_d(t), q̈_d(t) that a joint controller
follows (:mod:`recorder.scenarios`); it is the default for robots other than paper16 because a
torque excitation cannot be tuned blindly to stay inside unknown joint limits.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid.errors import UsageError

FloatArray = NDArray[np.float64]

# Paper Table II: F_k = a_k sin(ω_k t) + b_k for joints 1..4 of a limb (HAA, HFE, KFE, AFE).
TABLE_II: Mapping[str, tuple[float, float, float]] = {
    "HAA": (6.0, np.pi, 0.0),
    "HFE": (6.0, np.pi, 7.5),
    "KFE": (-3.0, np.pi, -9.0),
    "AFE": (5.0, np.pi, 5.5),
}


@dataclass(frozen=True)
class TorqueSinusoids:
    """τ_j(t) = a_j sin(ω_j t) + b_j, one sinusoid per joint.

    Attributes:
        amplitude: (J,) a [N·m]; omega: (J,) ω [rad/s]; bias: (J,) b [N·m].
    """

    amplitude: FloatArray
    omega: FloatArray
    bias: FloatArray

    def torque(self, t: float) -> FloatArray:
        """(J,) motor torque [N·m] at time ``t`` [s]."""
        return self.amplitude * np.sin(self.omega * t) + self.bias

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (for the ``excitation`` metadata)."""
        return {
            "kind": "torque_sinusoids",
            "formula": "tau = a*sin(omega*t) + b",
            "a": self.amplitude.tolist(),
            "omega": self.omega.tolist(),
            "b": self.bias.tolist(),
        }


def sinusoids_by_suffix(
    joint_names: Sequence[str], table: Mapping[str, tuple[float, float, float]]
) -> TorqueSinusoids:
    """Sinusoids from a table keyed by joint name or by the suffix after the last ``_``.

    Raises:
        UsageError: a joint matches no entry of the table.
    """
    rows = []
    for name in joint_names:
        key = name if name in table else name.rsplit("_", 1)[-1]
        if key not in table:
            raise UsageError(
                f"no sinusoid for joint {name!r}; expected a key among {sorted(table)} "
                "(a joint name or its suffix); give one per joint"
            )
        rows.append(table[key])
    values = np.array(rows, dtype=np.float64).reshape(-1, 3)
    return TorqueSinusoids(values[:, 0].copy(), values[:, 1].copy(), values[:, 2].copy())


def parse_sinusoids(text: str) -> dict[str, tuple[float, float, float]]:
    """Parse ``"KEY=a,omega,b;KEY=a,omega,b"`` (KEY a joint name or suffix, ω in rad/s).

    Raises:
        UsageError: the text does not follow that form.
    """
    table: dict[str, tuple[float, float, float]] = {}
    for item in filter(None, (part.strip() for part in text.split(";"))):
        key, sep, values = item.partition("=")
        try:
            a, w, b = (float(v) for v in values.split(","))
        except ValueError:
            sep = ""
        if not sep or not key.strip():
            raise UsageError(
                f"bad sinusoid {item!r}; expected KEY=a,omega,b (e.g. HFE=6,3.14,7.5)"
            )
        table[key.strip()] = (a, w, b)
    if not table:
        raise UsageError("empty --sinusoids; expected KEY=a,omega,b;KEY=a,omega,b")
    return table


@dataclass(frozen=True)
class TorqueMultisine:
    """τ_j(t) = b_j + Σ_h A_jh sin(2π f_h t + φ_jh): a multisine around Table II's bias.

    Attributes:
        bias: (J,) [N·m]; amplitude: (J, H) [N·m]; frequency_hz: (H,) [Hz]; phase: (J, H) [rad].
    """

    bias: FloatArray
    amplitude: FloatArray
    frequency_hz: FloatArray
    phase: FloatArray

    def torque(self, t: float) -> FloatArray:
        """(J,) motor torque [N·m] at time ``t`` [s]."""
        angle = 2.0 * np.pi * self.frequency_hz * t + self.phase
        return self.bias + np.sum(self.amplitude * np.sin(angle), axis=1)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {
            "kind": "torque_multisine",
            "formula": "tau = b + sum_h A_h*sin(2*pi*f_h*t + phi_h)",
            "b": self.bias.tolist(),
            "A": self.amplitude.tolist(),
            "f_hz": self.frequency_hz.tolist(),
            "phi": self.phase.tolist(),
        }


def multisine_from_sinusoids(
    base: TorqueSinusoids, rng: np.random.Generator, *, frequencies_hz: Sequence[float]
) -> TorqueMultisine:
    """A multisine with the same bias and the same RMS as each joint's sinusoid.

    The amplitude of each sinusoid is spread evenly over the harmonics (equal power), with
    random phases, so the torque's RMS about the bias equals |a_j|/√2 as in Table II.
    """
    f = np.asarray(frequencies_hz, dtype=np.float64)
    h = f.size
    amplitude = np.repeat(np.abs(base.amplitude)[:, None] / np.sqrt(h), h, axis=1)
    phase = rng.uniform(0.0, 2.0 * np.pi, size=amplitude.shape)
    return TorqueMultisine(base.bias.copy(), amplitude, f, phase)


@dataclass(frozen=True)
class FourierTrajectory:
    """q_d(t) = q0 + Σ_l [a_l sin(l ω_f t) + b_l cos(l ω_f t)] / (l ω_f) (Swevers et al. 1997).

    Attributes:
        q0: (J,) centre [rad]; a, b: (J, L) coefficients [rad/s]; omega_f: fundamental [rad/s].
    """

    q0: FloatArray
    a: FloatArray
    b: FloatArray
    omega_f: float

    def _terms(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        w = self.omega_f * np.arange(1, self.a.shape[1] + 1)
        s, c = np.sin(w * t), np.cos(w * t)
        q = self.q0 + (self.a * s - self.b * c) @ (1.0 / w)
        dq = self.a @ c + self.b @ s
        ddq = (-self.a * s + self.b * c) @ w
        return q, dq, ddq

    def state(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(J,) q_d [rad], q̇_d [rad/s], q̈_d [rad/s²] at ``t`` [s]."""
        return self._terms(t)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {
            "kind": "fourier_trajectory",
            "formula": "q = q0 + sum_l (a_l sin(l w t) - b_l cos(l w t))/(l w)",
            "q0": self.q0.tolist(),
            "a": self.a.tolist(),
            "b": self.b.tolist(),
            "omega_f": self.omega_f,
        }


def fourier_in_limits(
    lower: FloatArray,
    upper: FloatArray,
    rng: np.random.Generator,
    *,
    harmonics: int = 5,
    base_frequency_hz: float = 0.2,
    fill: float = 0.6,
    max_amplitude: float = 0.8,
) -> FourierTrajectory:
    """A random Fourier trajectory that stays inside ``[lower, upper]`` (J,) with margin.

    Each joint swings about the middle of its range by at most ``fill`` x half the range
    (capped at ``max_amplitude`` [rad]); the bound is checked over a whole period and the
    coefficients are scaled to meet it. Joints without limits (lower >= upper) swing about 0.
    """
    limited = upper > lower
    centre = np.where(limited, 0.5 * (lower + upper), 0.0)
    half = np.where(limited, 0.5 * (upper - lower), np.pi)
    reach = np.minimum(fill * half, max_amplitude)
    j = lower.size
    omega_f = 2.0 * np.pi * base_frequency_hz
    w = omega_f * np.arange(1, harmonics + 1)
    # Coefficients in [rad/s], falling with the harmonic so q̈ stays moderate.
    a = rng.normal(size=(j, harmonics)) * w / w[0] ** 0.5 / np.arange(1, harmonics + 1)
    b = rng.normal(size=(j, harmonics)) * w / w[0] ** 0.5 / np.arange(1, harmonics + 1)
    period = 2.0 * np.pi / omega_f
    t = np.linspace(0.0, period, 2001)
    s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
    offset = (s @ (a / w).T) - (c @ (b / w).T)  # (T, J)
    excursion = np.max(np.abs(offset - offset.mean(axis=0)), axis=0)
    scale = reach / np.maximum(excursion, 1e-12)
    a, b = a * scale[:, None], b * scale[:, None]
    q0 = centre - offset.mean(axis=0) * scale
    return FourierTrajectory(q0, a, b, omega_f)


@dataclass(frozen=True)
class SampledTrajectory:
    """A trajectory given as samples (a ``legid-excite`` file), interpolated linearly.

    Attributes:
        t_s: (T,) [s] from 0; q, dq, ddq: (T, J) in the simulator's joint order; source: the
            file it came from.
    """

    t_s: FloatArray
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    source: str

    @classmethod
    def from_file(cls, path: str, joint_names: Sequence[str]) -> SampledTrajectory:
        """Read ``path`` (CSV or MCAP of ``legid-excite``) and order its joints as the robot's.

        Raises:
            RecordingError: unreadable file. UsageError: its joints are not the robot's.
        """
        from legid.excitation.trajectory_file import read_trajectory

        trajectory = read_trajectory(path)
        missing = [j for j in joint_names if j not in trajectory.joint_names]
        extra = [j for j in trajectory.joint_names if j not in joint_names]
        if missing or extra:
            raise UsageError(
                f"{path} does not fit this robot: "
                + (f"no data for joint(s) {', '.join(missing)}" if missing else "")
                + ("; " if missing and extra else "")
                + (f"unknown joint(s) {', '.join(extra)}" if extra else "")
                + "; design it for this URDF (legid-excite with the same robot)"
            )
        q, dq, ddq = trajectory.columns(list(joint_names))
        return cls(trajectory.t_s, q, dq, ddq, str(path))

    @property
    def duration_s(self) -> float:
        """The span the samples cover: the last time plus one sample interval [s]."""
        return float(2.0 * self.t_s[-1] - self.t_s[-2])

    def state(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(J,) q_d [rad], q̇_d [rad/s], q̈_d [rad/s²] at ``t`` [s] (held after the end)."""
        k = int(np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, self.t_s.size - 2))
        w = float(np.clip((t - self.t_s[k]) / (self.t_s[k + 1] - self.t_s[k]), 0.0, 1.0))
        q, dq, ddq = ((1.0 - w) * a[k] + w * a[k + 1] for a in (self.q, self.dq, self.ddq))
        return q, dq, ddq

    def describe(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"kind": "trajectory_file", "file": Path(self.source).name,
                "samples": int(self.t_s.size), "duration_s": self.duration_s}
