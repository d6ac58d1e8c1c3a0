"""The pieces a recording is simulated in, and the joint friction a run applies."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from recorder.sim import BaseState

FloatArray = NDArray[np.float64]

__all__ = ["JointFriction", "StepBlock"]


@dataclass(frozen=True)
class JointFriction:
    """Friction of every joint and how the simulator applies it.

    Attributes:
        fv, fc, fo: (J,) viscous [N·m·s/rad], Coulomb [N·m] and offset [N·m] friction.
        stiction: Coulomb friction as velocity motors bounded by ``fc`` (a joint at rest
            sticks); False: the explicit torque −fc·sgn(q̇) of the analyzer's model.
        substeps: simulator steps per sample (viscous friction is explicit).
        coulomb_kick: (J,) velocity change [rad/s] explicit Coulomb friction gives a joint at
            rest in one step, fc·h / I (zeros with stiction): its dither about zero velocity.
    """

    fv: FloatArray
    fc: FloatArray
    fo: FloatArray
    stiction: bool
    substeps: int
    coulomb_kick: FloatArray

    def describe(self) -> dict[str, object]:
        """JSON-ready description (for the excitation metadata)."""
        return {
            "coulomb": "stiction motor" if self.stiction else "explicit",
            "substeps": self.substeps,
            "fv": float(self.fv[0]) if len(self.fv) else 0.0,
            "fc": float(self.fc[0]) if len(self.fc) else 0.0,
            "fo": float(self.fo[0]) if len(self.fo) else 0.0,
        }


@dataclass(frozen=True)
class StepBlock:
    """Samples k0 .. k0 + m of a run (m steps; the last state is the next block's first).

    Attributes:
        k0: index of the first sample.
        q, dq: (m + 1, J) exact joint positions [rad] and velocities [rad/s].
        tau: (m, J) motor torques [N·m] held over each sample.
        states: m + 1 base states.
        target_position: (m, 3) / target_rotation: (m, 3, 3) prescribed base pose.
        contacts: foot -> ((m, 3) force [N], (m, 3) torque [N·m]) in the world frame.
        command: (m, J) the drives' commanded torques [N·m] when they differ from ``tau`` (the
            profile's actuator noise), else None.
    """

    k0: int
    q: FloatArray
    dq: FloatArray
    tau: FloatArray
    states: BaseState
    target_position: FloatArray
    target_rotation: FloatArray
    contacts: dict[str, tuple[FloatArray, FloatArray]]
    command: FloatArray | None = None

    @property
    def size(self) -> int:
        """m, the number of samples (steps) of the block."""
        return int(self.tau.shape[0])
