"""The accelerometer's constant bias b in the design criterion: estimated or propagated.

``legid-analyze`` (``accel_bias`` ``auto``/``on``, ``legid.accel_bias``) estimates b with each
limb's base parameters θ: its rows gain the nuisance columns ``−G_k θ`` (k = x, y, z), where
``G_k θ = ∂τ/∂f_k =: J_k(q)`` is the torque's change per unit specific force (q only). With
A = W_bᵀW_b the information of θ alone, b = W_bᵀJ and D = JᵀJ, the information of θ with b
estimated is the Schur complement

    S = A − b D⁻¹ bᵀ = W_pᵀW_p,   W_p = (I − P_J) W_b,   P_J = J J⁺,

the θ block of the inverse of the augmented information ``[[A, −b], [−bᵀ, D]]`` inverted. Its
log det is log det(augmented) − log det D; its condition is cond(W_p)². For any criterion
φ(W_p), dφ = Σ C ⊙ dW_p with C in the range of I − P_J gives

    dφ = Σ C ⊙ dW_b − Σ (C (J⁺W_b)ᵀ) ⊙ dJ

(``P_J``'s derivative acts through J⁺ only on that range). With the bias not estimated
(``off``), its σ_β enters as a propagated error instead (:func:`propagated_bias_term`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from legid.regressors import BaseMotion, LimbRegressor

FloatArray = NDArray[np.float64]

_FD_STEP = 1e-6


def force_sensitivity(regressor: LimbRegressor, delta: FloatArray, q: FloatArray,
                      *, partials: bool = True) -> tuple[FloatArray, FloatArray]:
    """J (M, n, 3) = ∂τ/∂f [N·m per m/s²] at positions ``q`` (M, n) for standard parameters
    ``delta``, and (``partials``) its forward-difference partials DJ (n, M, n, 3) in each
    joint's q (empty otherwise)."""
    M, n = q.shape
    steps = [np.zeros(n)] + ([_FD_STEP * np.eye(n)[j] for j in range(n)] if partials else [])
    qs = np.vstack([np.tile(q + h, (3, 1)) for h in steps])  # (B·3·M, n)
    force = np.repeat(np.eye(3), M, axis=0)
    motion = BaseMotion(np.zeros((qs.shape[0], 3)), np.zeros((qs.shape[0], 3)),
                        np.tile(force, (len(steps), 1)))
    zero = np.zeros_like(qs)
    tau = regressor.inverse_dynamics(qs, zero, zero, motion) @ delta
    tau = tau.reshape(len(steps), 3, M, n).transpose(0, 2, 3, 1)  # (B, M, n, 3)
    return tau[0], (tau[1:] - tau[0]) / _FD_STEP


def project_out(A: FloatArray, J: FloatArray) -> tuple[FloatArray, FloatArray]:
    """W_p = (I − P_J) A and K = J⁺A (3, n_b) for stacked rows A (R, n_b), J (R, 3)."""
    K = np.asarray(np.linalg.lstsq(J, A, rcond=None)[0], dtype=np.float64)
    return np.asarray(A - J @ K, dtype=np.float64), K


def schur_information(A: FloatArray, J: FloatArray) -> FloatArray:
    """(n_b, n_b) information of θ with b estimated: W_pᵀW_p of rows A (R, n_b), J (R, 3)."""
    W_p, _ = project_out(A, J)
    return W_p.T @ W_p


def projected_partials(C: FloatArray, K: FloatArray, Db: FloatArray, DJ: FloatArray
                       ) -> FloatArray:
    """c (3n, M): a criterion's partials in the samples' q, q̇, q̈ from its coefficients C
    (M, n, n_b) on W_p (module docstring), W_b's partials Db (3n, M, n, n_b), J's DJ
    (n, M, n, 3) and K = J⁺W_b."""
    n = DJ.shape[0]
    c = np.einsum("kjb,skjb->sk", C, Db)
    c[:n] -= np.einsum("kja,skja->sk", np.einsum("kjb,ab->kja", C, K), DJ)
    return np.asarray(c)


def propagated_bias_term(Wb: FloatArray, Db: FloatArray, J: FloatArray, DJ: FloatArray,
                         A_inv: FloatArray, kappa: float) -> tuple[float, FloatArray]:
    """log det(I + κ bᵀA⁻¹b) and its partials c (3n, M) in the samples' q, q̇, q̈: the bias β
    not estimated moves the estimate by A⁻¹bβ, b = Σ_k W_kᵀ J_k; log det(σ_τ²A⁻¹ +
    σ_β²A⁻¹bbᵀA⁻¹) = log det(σ_τ²A⁻¹) + this, κ = (N / M) σ_β² / σ_τ² (rows Wb (M, n, n_b),
    J (M, n, 3), their partials Db, DJ as :func:`projected_partials`)."""
    n = DJ.shape[0]
    b = np.einsum("kjb,kja->ba", Wb, J)
    G = b.T @ A_inv @ b
    _, logdet = np.linalg.slogdet(np.eye(3) + kappa * G)
    P = np.linalg.inv(np.eye(3) / kappa + G)
    Q = A_inv @ b @ P
    R = Q @ b.T @ A_inv
    dW = 2.0 * np.einsum("kja,ba->kjb", J, Q) - 2.0 * np.einsum("kjb,bc->kjc", Wb, R)
    dJ = 2.0 * np.einsum("kjb,ba->kja", Wb, Q)
    c = np.einsum("kjb,skjb->sk", dW, Db)
    c[:n] += np.einsum("kja,skja->sk", dJ, DJ)
    return float(logdet), np.asarray(c)


def marginal_bias_term(Wb: FloatArray, Db: FloatArray, J: FloatArray, DJ: FloatArray,
                       A_inv: FloatArray, kappa: float) -> tuple[float, FloatArray]:
    """log det(C + I/κ) − log det(C + I/κ − bᵀA⁻¹b) and its partials c (3n, M): b estimated
    with θ under its prior σ_β (κ as :func:`propagated_bias_term`), C = Σ J_kᵀJ_k. Added to
    −log det(A/M) it is −log det of θ's marginal information; where the motion determines b
    (C ≫ I/κ) that is the Schur complement's, where it does not (C ≪ I/κ) the propagated
    term's: the smooth form of the analysis' ``auto`` choice."""
    n = DJ.shape[0]
    b = np.einsum("kjb,kja->ba", Wb, J)
    G = b.T @ A_inv @ b
    prior = np.eye(3) / kappa
    C = np.einsum("kja,kjc->ac", J, J)
    (_, outer), (_, inner) = np.linalg.slogdet(C + prior), np.linalg.slogdet(C + prior - G)
    P1, P2 = np.linalg.inv(C + prior), np.linalg.inv(C + prior - G)
    Q = A_inv @ b @ P2
    R = Q @ b.T @ A_inv
    dW = 2.0 * np.einsum("kja,ba->kjb", J, Q) - 2.0 * np.einsum("kjb,bc->kjc", Wb, R)
    dJ = 2.0 * np.einsum("kjb,ba->kja", Wb, Q) + 2.0 * np.einsum("kja,ac->kjc", J, P1 - P2)
    c = np.einsum("kjb,skjb->sk", dW, Db)
    c[:n] += np.einsum("kja,skja->sk", dJ, DJ)
    return float(outer - inner), np.asarray(c)


__all__ = [
    "force_sensitivity",
    "marginal_bias_term",
    "project_out",
    "projected_partials",
    "propagated_bias_term",
    "schur_information",
]
