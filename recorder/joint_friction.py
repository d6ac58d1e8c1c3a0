"""Joint friction suited to the robot's size, and the sub-steps that keep it stable.

paper16 keeps the paper's f_v = f_c = 1 on every joint. Another robot gets the same friction
relative to its size: with ``s`` its median joint inertia (diagonal of the fixed-base mass
matrix at the zero pose) over paper16's and ``μ`` its moving mass (every link below a joint)
over paper16's,

    f_v = s · 1 N·m·s/rad   (the same time constant I / f_v),
    f_c = √(s μ) · 1 N·m    (torques scale as m·L and inertias as m·L², so m·L = √(I·m)),

rounded to two significant digits. Viscous friction is applied explicitly, which is stable only
while f_v·h·λ_max(M⁻¹) < 2 for the step h (accurate when ≪ 1): :func:`substeps` splits a
sample into enough steps of the simulator that it is at most :data:`MAX_DAMPING_PER_STEP`
(M at the zero pose; paper16 needs 0.042 at 1 kHz, one step).

Coulomb friction as the explicit torque −f_c·sgn(q̇) (the analyzer's model, and PyBullet's
fastest) kicks a joint at rest by up to h·|M⁻¹|·f_c each step (:func:`coulomb_kick`), so it dithers
about zero velocity; the analyzer's model still holds exactly, but on a light joint the kick is
rad/s per step (solo12 with f_c = 1: 6 rad/s). :func:`needs_stiction` says when the kick exceeds
:data:`MAX_COULOMB_KICK` (paper16 with f_c = 1: 0.048 rad/s); the recorder then models Coulomb
friction with stiction (velocity motors bounded by f_c, 3–5× slower per PyBullet step).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from legid.errors import UsageError

FloatArray = NDArray[np.float64]

PAPER16_JOINT_INERTIA = 4.7787  # [kg·m²] median diagonal of paper16's mass matrix at q = 0
PAPER16_MOVING_MASS = 56.21  # [kg] paper16's links below a joint
MAX_DAMPING_PER_STEP = 0.1  # [-] f_v·h·λ_max(M⁻¹) per simulator step
MAX_SUBSTEPS = 64
MAX_COULOMB_KICK = 0.1  # [rad/s] velocity change per step an explicit fc·sgn(q̇) may cause

__all__ = ["coulomb_kick", "needs_stiction", "scaled_friction", "substeps"]


def _two_digits(x: float) -> float:
    return float(f"{x:.2g}")


def scaled_friction(joint_inertia: FloatArray, moving_mass: float) -> tuple[float, float]:
    """(f_v [N·m·s/rad], f_c [N·m]) for a robot with these (J,) joint inertias [kg·m²] and
    moving mass [kg] (the module's rule; paper16 gives 1, 1)."""
    s = float(np.median(joint_inertia)) / PAPER16_JOINT_INERTIA
    mu = moving_mass / PAPER16_MOVING_MASS
    return _two_digits(s), _two_digits(math.sqrt(max(s * mu, 0.0)))


def substeps(mass_matrix: FloatArray, fv: float, dt: float) -> int:
    """Simulator steps per sample of ``dt`` [s] that keep explicit viscous friction ``fv``
    [N·m·s/rad] stable for the (J, J) joint-space mass matrix [kg·m²]: f_v·h·λ_max(M⁻¹) ≤
    :data:`MAX_DAMPING_PER_STEP` (the explicit damper's step is unstable beyond 2).

    Raises:
        UsageError: more than :data:`MAX_SUBSTEPS` would be needed.
    """
    if fv <= 0.0 or not len(mass_matrix):
        return 1
    lightest = float(np.linalg.eigvalsh(mass_matrix).min())
    if lightest <= 0.0:
        raise UsageError(
            f"the joints have a direction without inertia (smallest mass-matrix eigenvalue "
            f"{lightest:.3g} kg·m²) but fv = {fv}; set --fv 0 or give the links mass")
    needed = math.ceil(fv * dt / (MAX_DAMPING_PER_STEP * lightest) - 1e-12)
    if needed > MAX_SUBSTEPS:
        raise UsageError(
            f"fv = {fv} N·m·s/rad is too strong for this robot's lightest joint motion "
            f"({lightest:.3g} kg·m²) at a {1 / dt:g} Hz joint rate ({needed} simulator steps "
            f"per sample, at most {MAX_SUBSTEPS}); lower --fv or raise --joint-rate")
    return max(needed, 1)


def coulomb_kick(mass_matrix: FloatArray, fc: FloatArray, h: float) -> FloatArray:
    """(J,) the largest velocity change [rad/s] explicit Coulomb friction ``fc`` (J,) [N·m]
    gives each joint in a step of ``h`` [s]: h·|M⁻¹|·fc (the dither of a joint about rest)."""
    if not len(mass_matrix):
        return np.zeros(0)
    return np.asarray(h * (np.abs(np.linalg.inv(mass_matrix)) @ fc), dtype=np.float64)


def needs_stiction(kick: FloatArray) -> bool:
    """True when explicit Coulomb friction would kick a joint by more than
    :data:`MAX_COULOMB_KICK` per step (see :func:`coulomb_kick`)."""
    return bool(len(kick)) and float(np.max(kick)) > MAX_COULOMB_KICK
