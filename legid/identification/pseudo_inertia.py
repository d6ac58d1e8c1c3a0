"""Pseudo-inertia matrices, the per-body consistency checks and the log-det divergence.

A rigid body's 10 inertial parameters about a frame, in pinocchio's order
``φ = [m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` (``I`` about the frame's
origin), are linear in its *pseudo-inertia* (Wensing, Kim & Slotine 2017)::

    J(φ) = [[Σ, h], [hᵀ, m]] = ∫ [x; 1][x; 1]ᵀ dm,   Σ = ½ tr(I)·1 − I,   h = m c,

so J = Σ_i φ_i E_i with constant symmetric 4×4 matrices E_i (:data:`BASIS`). A density exists
for φ (the body is *physically consistent*) when J ⪰ 0; J ≻ 0 is equivalent to m > 0 together
with a positive definite second moment about the centre of mass Σ_c = Σ − h hᵀ/m, whose
eigenvalues s_i give the principal moments of inertia about the centre of mass
I_i = s_j + s_k: each *triangle inequality* I_j + I_k − I_i = 2 s_i > 0 is one eigenvalue of Σ_c.

The entropic (log-det Bregman) divergence of Lee, Wensing & Park (IEEE T-RO 2020)::

    d(J ‖ J₀) = −log det(J J₀⁻¹) + tr(J₀⁻¹ J) − 4 ≥ 0   (= 0 only at J = J₀)

is the KL divergence of the two bodies' Gaussian mass distributions, invariant under a change of
frame or units (``d(A J Aᵀ ‖ A J₀ Aᵀ) = d(J ‖ J₀)``), and infinite on the boundary J ⪰ 0, J
singular: a regularizer that keeps every body inside the consistent set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from legid.errors import IdentificationError

FloatArray = NDArray[np.float64]

#: Positions of (I_xx, I_xy, I_yy, I_xz, I_yz, I_zz) in the 3×3 tensor.
_TENSOR_INDEX = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))


def _basis() -> FloatArray:
    """(10, 4, 4) E_i with J(φ) = Σ_i φ_i E_i."""
    E = np.zeros((10, 4, 4))
    E[0, 3, 3] = 1.0
    for axis in range(3):
        E[1 + axis, axis, 3] = E[1 + axis, 3, axis] = 1.0
    for k, (a, b) in enumerate(_TENSOR_INDEX):
        unit = np.zeros((3, 3))
        unit[a, b] = unit[b, a] = 1.0
        # Σ = ½ tr(I)·1 − I is linear in the six tensor entries.
        E[4 + k, :3, :3] = 0.5 * np.trace(unit) * np.eye(3) - unit
    return E


BASIS: FloatArray = _basis()
"""(10, 4, 4) constant matrices E_i with ``J(φ) = Σ_i φ_i E_i``."""


def inertia_tensor(phi: ArrayLike) -> FloatArray:
    """(..., 3, 3) rotational inertia about the frame's origin from φ (..., 10)."""
    p = np.asarray(phi, dtype=np.float64)
    out = np.zeros((*p.shape[:-1], 3, 3))
    for k, (a, b) in enumerate(_TENSOR_INDEX):
        out[..., a, b] = out[..., b, a] = p[..., 4 + k]
    return out


def pseudo_inertia(phi: ArrayLike) -> FloatArray:
    """(..., 4, 4) pseudo-inertia J of inertial parameters φ (..., 10) [kg·m², kg·m, kg]."""
    p = np.asarray(phi, dtype=np.float64)
    if p.shape[-1:] != (10,):
        raise IdentificationError(
            f"expected inertial parameters with a last axis of 10, got shape {p.shape}"
        )
    return np.asarray(np.einsum("...i,ijk->...jk", p, BASIS))


def from_pseudo_inertia(J: ArrayLike) -> FloatArray:
    """(..., 10) inertial parameters φ of pseudo-inertia matrices (..., 4, 4)."""
    M = np.asarray(J, dtype=np.float64)
    sym = 0.5 * (M + np.swapaxes(M, -1, -2))
    sigma = sym[..., :3, :3]
    tensor = np.trace(sigma, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) - sigma
    out = np.empty((*M.shape[:-2], 10))
    out[..., 0] = sym[..., 3, 3]
    out[..., 1:4] = sym[..., :3, 3]
    for k, (a, b) in enumerate(_TENSOR_INDEX):
        out[..., 4 + k] = tensor[..., a, b]
    return out


def log_det_divergence(J: ArrayLike, J0: ArrayLike) -> float:
    """d(J ‖ J₀) = −log det(J J₀⁻¹) + tr(J₀⁻¹ J) − 4 (inf when J is not positive definite).

    Raises:
        IdentificationError: J₀ is not positive definite.
    """
    A = np.asarray(J, dtype=np.float64)
    B = np.asarray(J0, dtype=np.float64)
    sign0, logdet0 = np.linalg.slogdet(B)
    if sign0 <= 0 or not np.all(np.linalg.eigvalsh(B) > 0):
        raise IdentificationError(
            "the prior's pseudo-inertia is not positive definite (a massless or inconsistent "
            "body); give the prior a physically consistent inertial for every moving body"
        )
    if not np.all(np.linalg.eigvalsh(0.5 * (A + A.T)) > 0):
        return float("inf")
    _, logdet = np.linalg.slogdet(A)
    return float(-(logdet - logdet0) + np.trace(np.linalg.solve(B, A)) - A.shape[0])


@dataclass(frozen=True)
class BodyConsistency:
    """The physical-consistency checks of one body's inertial parameters.

    Attributes:
        name: the body (its link name).
        mass: m [kg].
        min_eigenvalue: smallest eigenvalue of the pseudo-inertia J [kg·m² or kg].
        relative_min_eigenvalue: the same divided by the largest (scale-free).
        principal_moments: (3,) principal moments of inertia about the centre of mass [kg·m²]
            (NaN when m ≤ 0).
        triangle_margin: min over i of (I_j + I_k − I_i) / (I_1 + I_2 + I_3): > 0 when every
            triangle inequality holds strictly (NaN when m ≤ 0).
    """

    name: str
    mass: float
    min_eigenvalue: float
    relative_min_eigenvalue: float
    principal_moments: FloatArray
    triangle_margin: float

    @property
    def positive_mass(self) -> bool:
        return self.mass > 0

    @property
    def positive_definite(self) -> bool:
        return self.min_eigenvalue > 0

    @property
    def triangle(self) -> bool:
        return bool(np.isfinite(self.triangle_margin) and self.triangle_margin > 0)

    @property
    def consistent(self) -> bool:
        """m > 0, J positive definite and the triangle inequalities (all three checks)."""
        return self.positive_mass and self.positive_definite and self.triangle


def check_body(phi: ArrayLike, name: str = "") -> BodyConsistency:
    """The consistency checks of one body's φ (10,) about any frame.

    The three checks are computed independently: the mass, the eigenvalues of J, and the
    principal moments of the inertia about the centre of mass
    ``I_c = I_o − m (|c|²·1 − c cᵀ)`` (parallel-axis theorem).
    """
    p = np.asarray(phi, dtype=np.float64)
    J = pseudo_inertia(p)
    eig = np.linalg.eigvalsh(J)
    scale = float(np.max(np.abs(eig))) or 1.0
    m = float(p[0])
    if m > 0:
        c = p[1:4] / m
        inertia_c = inertia_tensor(p) - m * (float(c @ c) * np.eye(3) - np.outer(c, c))
        moments = np.linalg.eigvalsh(inertia_c)
        total = float(moments.sum())
        margins = total - 2.0 * moments  # I_j + I_k − I_i for each i
        margin = float(margins.min() / total) if total > 0 else float("-inf")
    else:
        moments = np.full(3, np.nan)
        margin = float("nan")
    return BodyConsistency(
        name=name,
        mass=m,
        min_eigenvalue=float(eig[0]),
        relative_min_eigenvalue=float(eig[0] / scale),
        principal_moments=np.asarray(moments, dtype=np.float64),
        triangle_margin=margin,
    )
