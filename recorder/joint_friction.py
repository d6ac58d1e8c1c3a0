"""Joint friction suited to the robot's size, and the sub-steps that keep it stable.

paper16 keeps the paper's f_v = f_c = 1 on every joint. Another robot gets the same friction
relative to its size: with ``s`` its median joint inertia (diagonal of the fixed-base mass
matrix at the zero pose) over paper16's and ``μ`` its moving mass (every link below a joint)
over paper16's,

    f_v = s · 1 N·m·s/rad   (the same time constant I / f_v),
    f_c = √(s μ) · 1 N·m    (torques scale as m·L and inertias as m·L², so m·L = √(I·m)),

rounded to two significant digits. Viscous friction is applied explicitly, which is stable only
while f_v·h / I ≪ 1 for the step h: :func:`substeps` splits a sample into enough steps of the
simulator that f_v·h ≤ :data:`MAX_DAMPING_PER_STEP`·I on every joint.

Coulomb friction as the explicit torque −f_c·sgn(q̇) (the analyzer's model, and PyBullet's
fastest) kicks a joint at rest by f_c·h / I each step, so it dithers about zero velocity: on a
light joint that is the chattering of issue 15. :func:`needs_stiction` says when the kick exceeds
:data:`MAX_COULOMB_KICK` (0.01 rad/s: a dither of 1e-5 rad per step, below a 19-bit encoder's
step); the recorder then models Coulomb friction with stiction (velocity motors bounded by f_c,
3–5× slower per PyBullet step).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from legid.errors import UsageError

FloatArray = NDArray[np.float64]

PAPER16_JOINT_INERTIA = 4.7787  # [kg·m²] median diagonal of paper16's mass matrix at q = 0
PAPER16_MOVING_MASS = 56.21  # [kg] paper16's links below a joint
MAX_DAMPING_PER_STEP = 0.05  # [-] f_v·h / I per simulator step
INERTIA_MARGIN = 0.5  # the diagonal at the zero pose times this bounds it over the motion
MAX_SUBSTEPS = 64
MAX_COULOMB_KICK = 0.01  # [rad/s] velocity change per step an explicit fc·sgn(q̇) may cause

__all__ = ["needs_stiction", "scaled_friction", "substeps"]


def _two_digits(x: float) -> float:
    return float(f"{x:.2g}")


def scaled_friction(joint_inertia: FloatArray, moving_mass: float) -> tuple[float, float]:
    """(f_v [N·m·s/rad], f_c [N·m]) for a robot with these (J,) joint inertias [kg·m²] and
    moving mass [kg] (the module's rule; paper16 gives 1, 1)."""
    s = float(np.median(joint_inertia)) / PAPER16_JOINT_INERTIA
    mu = moving_mass / PAPER16_MOVING_MASS
    return _two_digits(s), _two_digits(math.sqrt(max(s * mu, 0.0)))


def substeps(joint_inertia: FloatArray, fv: float, dt: float) -> int:
    """Simulator steps per sample of ``dt`` [s] that keep explicit viscous friction ``fv``
    stable on joints of these (J,) inertias [kg·m²].

    Raises:
        UsageError: more than :data:`MAX_SUBSTEPS` would be needed.
    """
    inertia = INERTIA_MARGIN * float(np.min(joint_inertia)) if len(joint_inertia) else 0.0
    if fv <= 0.0:
        return 1
    if inertia <= 0.0:
        raise UsageError(
            f"a joint has no inertia to damp (mass-matrix diagonal {float(np.min(joint_inertia))}"
            f" kg·m²) but fv = {fv}; set fv to 0 or give the links below it mass")
    needed = math.ceil(fv * dt / (MAX_DAMPING_PER_STEP * inertia) - 1e-12)
    if needed > MAX_SUBSTEPS:
        raise UsageError(
            f"fv = {fv} N·m·s/rad is too strong for a joint of inertia "
            f"{inertia / INERTIA_MARGIN:.3g} kg·m² at a {1 / dt:g} Hz joint rate ({needed} "
            f"simulator steps per sample, at most {MAX_SUBSTEPS}); lower --fv or raise "
            "--joint-rate")
    return max(needed, 1)


def needs_stiction(joint_inertia: FloatArray, fc: float, h: float) -> bool:
    """True when explicit Coulomb friction ``fc`` [N·m] would kick the lightest of these (J,)
    joint inertias [kg·m²] by more than :data:`MAX_COULOMB_KICK` in a step of ``h`` [s]."""
    if fc <= 0.0 or not len(joint_inertia):
        return False
    lightest = float(np.min(joint_inertia))
    return lightest <= 0.0 or fc * h / lightest > MAX_COULOMB_KICK
