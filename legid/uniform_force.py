"""A limb's regressor rows under a uniform specific force, from its kinematics alone.

An accelerometer bias b (``legid.imu_bias``) moves the specific force the limb sees by the same
vector at every sample, and the inverse-dynamics rows are affine in the base acceleration:
``H(q, q̇, q̈; ω, ω̇, f + b) = H(q, q̇, q̈; ω, ω̇, f) + G(q) b``. ``G(q)`` is the static regressor
of the limb under a uniform force field, which needs only forward kinematics: for a body i
(mass m_i, first moment m_i c_i about its joint frame, origin p_i, rotation R_i, all in the base
frame) below joint k (axis z_k through p_k), the torque that a uniform acceleration a needs is
``z_k · ((p_i − p_k) × m_i a + (R_i m_i c_i) × a)`` (a revolute joint) or ``z_k · m_i a``
(prismatic). :class:`UniformForceRows` evaluates that for every sample at once (numpy), where
the full regressor costs one pinocchio call per sample. ``tests/test_uniform_force.py`` checks
it against pinocchio's regressor with the shifted base acceleration.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

if TYPE_CHECKING:
    from legid.regressors import LimbRegressor

FloatArray = NDArray[np.float64]


def _skew(u: FloatArray) -> FloatArray:
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


class UniformForceRows:
    """``G(q)`` of one limb: d rows / d (specific force in the IMU frame).

    Args:
        regressor: the limb's regressor (its reduced pinocchio model, joint and column order).
    Raises:
        ValueError: a limb joint is neither revolute nor prismatic (use pinocchio instead).
    """

    def __init__(self, regressor: LimbRegressor) -> None:
        model = regressor.reduced_model
        self._regressor = regressor
        data = model.createData()
        ids = [model.getJointId(name) for name in regressor.limb.joints]
        self._ids = ids
        self._parent = [int(model.parents[j]) for j in ids]
        self._placement_R = [np.array(model.jointPlacements[j].rotation) for j in ids]
        self._placement_p = [np.array(model.jointPlacements[j].translation) for j in ids]
        root = int(model.parents[ids[0]]) if ids else 0
        self._root = root
        # The root joint (the free flyer at identity) and everything above it: one placement.
        q0 = pin.neutral(model)
        pin.forwardKinematics(model, data, q0)
        self._root_R = np.array(data.oMi[root].rotation)
        self._root_p = np.array(data.oMi[root].translation)
        self._axis: list[FloatArray] = []
        self._revolute: list[bool] = []
        for j in ids:
            v = np.zeros(model.nv)
            v[model.joints[j].idx_v] = 1.0
            pin.forwardKinematics(model, data, q0, v)
            motion = data.v[j]  # S in the joint's own frame (parents at rest)
            angular, linear = np.array(motion.angular), np.array(motion.linear)
            if model.joints[j].nv != 1:
                raise ValueError(f"joint {model.names[j]} has {model.joints[j].nv} DoF")
            if np.linalg.norm(angular) > 0.5 and np.linalg.norm(linear) < 1e-12:
                self._axis.append(angular / np.linalg.norm(angular))
                self._revolute.append(True)
            elif np.linalg.norm(angular) < 1e-12 and np.linalg.norm(linear) > 0.5:
                self._axis.append(linear / np.linalg.norm(linear))
                self._revolute.append(False)
            else:
                raise ValueError(f"joint {model.names[j]} is neither revolute nor prismatic")
        position = {j: k for k, j in enumerate(ids)}
        # below[k]: the limb bodies whose joint has joint k among its ancestors (k itself too).
        self._below: list[list[int]] = []
        for j in ids:
            subtree = []
            for i, ji in enumerate(ids):
                a = ji
                while a != 0 and a != j:
                    a = int(model.parents[a])
                if a == j:
                    subtree.append(i)
            self._below.append(subtree)
        self._position = position
        self._imu_rotation = np.asarray(regressor.model.imu_rotation_in_base, dtype=np.float64)
        # Standard column -> column of the compact rows (body i's m, m·c: 4 i + 0..3), or -1;
        # each link's 10 inertial parameters lead its block of the standard vector.
        per_link = regressor.n_parameters // max(1, regressor.n_joints)
        link, kind = np.divmod(np.arange(regressor.n_parameters), per_link)
        self._source = np.where(kind < 4, 4 * link + kind, -1)

    def _kinematics(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(N, n, 3, 3) rotations, (N, n, 3) origins and (N, n, 3) axes of the limb joints'
        frames, in the base frame."""
        n_samples = q.shape[0]
        R: list[FloatArray] = []
        p: list[FloatArray] = []
        for k, _ in enumerate(self._ids):
            parent = self._parent[k]
            if parent in self._position:
                Rp, pp = R[self._position[parent]], p[self._position[parent]]
            else:  # the root
                Rp = np.broadcast_to(self._root_R, (n_samples, 3, 3))
                pp = np.broadcast_to(self._root_p, (n_samples, 3))
            R0 = Rp @ self._placement_R[k]
            p0 = pp + Rp @ self._placement_p[k]
            u = self._axis[k]
            if self._revolute[k]:
                c, s = np.cos(q[:, k]), np.sin(q[:, k])
                K = _skew(u)
                rot = (np.eye(3)[None] + s[:, None, None] * K[None]
                       + (1.0 - c)[:, None, None] * (K @ K)[None])
                R.append(R0 @ rot)
                p.append(p0)
            else:
                R.append(np.array(R0))
                p.append(p0 + (R0 @ u) * q[:, k, None])
        rotations = np.stack(R, axis=1)
        axes = np.einsum("nkij,kj->nki", rotations, np.asarray(self._axis))
        return rotations, np.stack(p, axis=1), axes

    def inertial_rows(self, q: FloatArray, offsets: FloatArray) -> FloatArray:
        """(m, N, n, 4 n): the limb joints' rows [N·m] for each of the (m, 3) specific-force
        offsets (IMU axes [m/s²]) in the columns of each body's m and m·c (body by body,
        pinocchio's order); a uniform force does not load the inertia columns."""
        n_samples, n = q.shape[0], len(self._ids)
        R, P, Z = self._kinematics(q)
        acc = np.asarray(offsets, dtype=np.float64) @ self._imu_rotation.T  # (m, 3) base frame
        m = acc.shape[0]
        D = P[:, None, :, :] - P[:, :, None, :]  # (N, k, i, 3): p_i − p_k
        out = np.empty((m, n_samples, n, n, 4))
        # Revolute k: m_i's column z·(d × a) = (z × d)·a; m c_i's, R_iᵀ (a × z).
        out[..., 0] = np.tensordot(acc, np.cross(Z[:, :, None, :], D), axes=([1], [3]))
        az = np.cross(acc[:, None, None, :], Z[None])  # (m, N, k, 3)
        # (m, N, 1, k, 3) @ (1, N, i, 3, 3) -> (m, N, i, k, 3): Σ_l (a × z_k)_l R_i[l, c]
        first = np.matmul(az[:, :, None], R[None])
        out[..., 1:] = np.swapaxes(first, 2, 3)
        for k in range(n):
            if not self._revolute[k]:  # prismatic: m_i's column z·a, none for m c_i
                out[:, :, k, :, 0] = (acc @ Z[:, k].T)[:, :, None]
                out[:, :, k, :, 1:] = 0.0
        below = np.zeros((n, n))
        for k, subtree in enumerate(self._below):
            below[k, subtree] = 1.0
        out *= below[None, None, :, :, None]
        return out.reshape(m, n_samples, n, 4 * n)


    def rows(self, q: FloatArray, offsets: FloatArray,
             columns: NDArray[np.intp] | None = None) -> FloatArray:
        """(m, N, n, p): the standard rows of :meth:`inertial_rows` (friction and inertia
        columns zero), or (m, N, n, len(columns)) of the standard ``columns`` only."""
        n_p = self._regressor.n_parameters
        source = self._source if columns is None else self._source[np.asarray(columns)]
        out = np.zeros((offsets.shape[0], q.shape[0], len(self._ids),
                        n_p if columns is None else len(source)))
        out[..., source >= 0] = self.inertial_rows(q, offsets)[..., source[source >= 0]]
        return out


__all__ = ["UniformForceRows"]
