"""A limb's joint-torque regressor on a moving base, for every sample at once (numpy).

``pin.computeJointTorqueRegressor`` costs one Python call per sample (about 6 µs for a 4-joint
limb on a free flyer), and the analysis evaluates it several times per sample and limb (the
measured rows, the discrete-momentum terms, the gyro re-runs). For a serial limb of revolute and
prismatic joints the same rows follow from the limb's forward kinematics
(``legid.uniform_force``) in a few array operations per chunk:

- **Motion**, in the base frame (instantaneously inertial; the base origin at rest, Galilean
  invariance), from the root out: ``ω_k = ω_λ + z_k q̇_k``,
  ``α_k = α_λ + z_k q̈_k + ω_λ × z_k q̇_k`` and the origin's classical acceleration
  ``p̈_k = p̈_λ + α_λ × r + ω_λ × (ω_λ × r)``, r = p_k − p_λ (a prismatic joint adds
  ``2 ω_λ × z_k q̇_k + z_k q̈_k`` and keeps ω, α).
- **Body regressor**, in the body frame, linear in ``[m, m c, I_xx, I_xy, I_yy, I_xz, I_yz,
  I_zz]`` (inertia about the joint frame origin, pinocchio's order): the force
  ``m p̈ + (α× + ω×ω×) m c`` and the moment ``m c × p̈ + I α + ω × I ω`` about the origin.
- **Projection** on every joint above the body: ``τ_j = z_j · (n_i + (p_i − p_j) × f_i)``
  (revolute) or ``z_j · f_i`` (prismatic).

``tests/test_limb_torque_rows.py`` checks it against pinocchio on several robots; it agrees to
round-off.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from legid.uniform_force import UniformForceRows

if TYPE_CHECKING:
    from legid.regressors import LimbRegressor

FloatArray = NDArray[np.float64]
Geometry = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]


#: Joint-position arrays whose kinematics are kept for reuse.
RECENT = 2


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross product along the first axis (components first, broadcast over the rest)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    out = np.empty((3, *np.broadcast_shapes(a0.shape, b0.shape)))
    np.multiply(a1, b2, out=out[0])
    out[0] -= a2 * b1
    np.multiply(a2, b0, out=out[1])
    out[1] -= a0 * b2
    np.multiply(a0, b1, out=out[2])
    out[2] -= a1 * b0
    return out


def _transpose_times(R: FloatArray, x: FloatArray) -> FloatArray:
    """``Rᵀ x`` for (3, 3, ...) rotations and (3, ...) vectors, components first."""
    out = np.empty((3, *np.broadcast_shapes(R.shape[2:], x.shape[1:])))
    for k in range(3):
        np.multiply(R[0, k], x[0], out=out[k])
        out[k] += R[1, k] * x[1]
        out[k] += R[2, k] * x[2]
    return out


def _times(R: FloatArray, x: FloatArray) -> FloatArray:
    """``R x`` for (3, 3, ...) rotations and (3, ...) vectors, components first."""
    return _transpose_times(np.swapaxes(R, 0, 1), x)


def _times_constant(R: FloatArray, C: FloatArray) -> FloatArray:
    """``R C`` for (3, 3, N) rotations and a constant (3, 3) matrix."""
    out = np.empty(R.shape)
    for a in range(3):
        for b in range(3):
            np.multiply(R[a, 0], C[0, b], out=out[a, b])
            out[a, b] += R[a, 1] * C[1, b]
            out[a, b] += R[a, 2] * C[2, b]
    return out


def _symmetric(u: FloatArray, x: FloatArray) -> FloatArray:
    """(6, ...): ``uᵀ I x`` as a linear form of ``[I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]``."""
    return np.stack([u[0] * x[0], u[0] * x[1] + u[1] * x[0], u[1] * x[1],
                     u[0] * x[2] + u[2] * x[0], u[1] * x[2] + u[2] * x[1], u[2] * x[2]])


class ColumnLayout:
    """Where a limb's numpy row values go among selected standard columns (e.g. the base
    parameters' independent ones, ``BaseParameters.reduce``).

    Attributes:
        width: the selected columns.
        source, joint, column: (S,) for each selected inertial column of each (joint, body)
            pair: its index in the flattened (10 · P) values, the joint and the output column.
        terms: friction term -> (joints, output columns) of the joints whose column is selected.
    """

    def __init__(self, pair_joint: NDArray[np.intp], pair_body: NDArray[np.intp],
                 inertial_index: NDArray[np.intp], term_index: dict[str, NDArray[np.intp]],
                 columns: NDArray[np.intp]) -> None:
        position = {int(c): o for o, c in enumerate(columns)}
        self.width = len(position)
        pairs = len(pair_joint)
        found = [(c * pairs + k, int(j), position[int(inertial_index[10 * i + c])])
                 for k, (j, i) in enumerate(zip(pair_joint, pair_body, strict=True))
                 for c in range(10) if int(inertial_index[10 * i + c]) in position]
        self.source, self.joint, self.column = (np.array([f[m] for f in found], dtype=np.intp)
                                                for m in range(3))
        self.terms = {term: (np.array([j for j, c in enumerate(index) if int(c) in position],
                                      dtype=np.intp),
                             np.array([position[int(c)] for c in index if int(c) in position],
                                      dtype=np.intp))
                      for term, index in term_index.items()}


class LimbTorqueRows(UniformForceRows):
    """The limb's inertial joint-torque rows, as ``pin.computeJointTorqueRegressor`` gives them
    for the limb joints and bodies.

    Args:
        regressor: the limb's regressor (its reduced pinocchio model, joint and column order).
    Raises:
        ValueError: a limb joint is neither revolute nor prismatic (use pinocchio instead).
    """

    def __init__(self, regressor: LimbRegressor) -> None:
        super().__init__(regressor)
        self._parent_position = [self._position.get(p, -1) for p in self._parent]
        pairs = [(j, i) for j, subtree in enumerate(self._below) for i in subtree]
        self._pair_joint = np.array([j for j, _ in pairs], dtype=np.intp)
        self._pair_body = np.array([i for _, i in pairs], dtype=np.intp)
        self._pair_revolute = np.array([self._revolute[j] for j, _ in pairs])
        #: The geometry of the last :data:`RECENT` joint positions (the analysis evaluates
        #: several motions at the same positions one after the other: measured, shifted,
        #: the encoder's error rows).
        self._recent: list[tuple[FloatArray, Geometry]] = []
        self._layouts: dict[bytes, ColumnLayout] = {}
        self._rodrigues = []
        for u in self._axis:
            K = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
            self._rodrigues.append((K, K @ K))

    @classmethod
    def of(cls, regressor: LimbRegressor) -> LimbTorqueRows | None:
        """The rows of ``regressor``'s limb, or None when a joint is neither revolute nor
        prismatic (pinocchio then evaluates them sample by sample)."""
        try:
            return cls(regressor)
        except ValueError:
            return None

    def _frames(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(3, 3, n, N) rotations, (3, n, N) origins and (3, n, N) axes of the limb joints'
        frames in the base frame, components first."""
        n_samples = q.shape[0]
        R: list[FloatArray] = []
        p: list[FloatArray] = []
        z: list[FloatArray] = []
        root_R = np.broadcast_to(self._root_R[:, :, None], (3, 3, n_samples))
        root_p = np.broadcast_to(self._root_p[:, None], (3, n_samples))
        for k, parent in enumerate(self._parent_position):
            Rp, pp = (root_R, root_p) if parent < 0 else (R[parent], p[parent])
            R0 = _times_constant(Rp, self._placement_R[k])
            p0 = pp + _times(Rp, np.broadcast_to(self._placement_p[k][:, None], (3, n_samples)))
            u = self._axis[k]
            axis = R0[:, 0] * u[0] + R0[:, 1] * u[1] + R0[:, 2] * u[2]
            if self._revolute[k]:
                K, K2 = self._rodrigues[k]
                c, s = np.cos(q[:, k]), np.sin(q[:, k])
                R.append(R0 + s * _times_constant(R0, K) + (1.0 - c) * _times_constant(R0, K2))
                p.append(p0)
            else:
                R.append(R0)
                p.append(p0 + axis * q[:, k])
            z.append(axis)
        return np.stack(R, axis=2), np.stack(p, axis=1), np.stack(z, axis=1)

    def inertial(self, q: FloatArray, dq: FloatArray, ddq: FloatArray, omega: FloatArray,
                 omega_dot: FloatArray, a_origin: FloatArray) -> FloatArray:
        """(N, n, 10 n) rows of the limb joints in the columns of its bodies.

        Args:
            q, dq, ddq: (N, n) joint positions, velocities, accelerations (limb order).
            omega, omega_dot: (N, 3) the base's angular velocity [rad/s] and acceleration
                [rad/s²], base frame.
            a_origin: (N, 3) the base origin's acceleration with gravity removed (the specific
                force there, sign as pinocchio's base acceleration) [m/s²], base frame.
        """
        return self.inertial_many(q, dq, ddq, [(omega, omega_dot, a_origin)])[0]

    def inertial_many(self, q: FloatArray, dq: FloatArray, ddq: FloatArray,
                      bases: list[tuple[FloatArray, FloatArray, FloatArray]]
                      ) -> list[FloatArray]:
        """:meth:`inertial` for several base motions (ω, ω̇, a_origin) at the same joint
        motion: the kinematics are computed once."""
        # Joint j's row of body i's columns is u·n + e·f, moment n and force f of body i.
        R, P, Z, u, e = self._geometry(q)
        return [self._rows(q.shape[0], R, P, Z, u, e, dq, ddq, *base) for base in bases]

    def inertial_rows(self, q: FloatArray, offsets: FloatArray) -> FloatArray:
        """:meth:`UniformForceRows.inertial_rows` (m, N, n, 4 n) from these kinematics: a
        uniform acceleration a gives the columns e·a of m and a × u of m c (no ω, no ω̇)."""
        n_samples, n = q.shape[0], len(self._ids)
        R, _, _, u, e = self._geometry(q)
        acc = np.asarray(offsets, dtype=np.float64) @ self._imu_rotation.T  # (m, 3) base frame
        out = np.zeros((acc.shape[0], n_samples, n, n, 4))
        for j, a in enumerate(acc):  # a in each body's frame, then per pair
            local = _transpose_times(R, np.broadcast_to(a[:, None, None], (3, *R.shape[2:])))
            local = local[:, self._pair_body]
            values = np.concatenate([(e[0] * local[0] + e[1] * local[1]
                                      + e[2] * local[2])[None], cross(local, u)])  # (4, P, N)
            out[j][:, self._pair_joint, self._pair_body, :] = values.transpose(2, 1, 0)
        return out.reshape(acc.shape[0], n_samples, n, 4 * n)

    def rows(self, q: FloatArray, offsets: FloatArray,
             columns: NDArray[np.intp] | None = None) -> FloatArray:
        """:meth:`UniformForceRows.rows` from these kinematics; of ``columns`` only, placed
        straight in them (the same numbers as the full rows' columns)."""
        if columns is None:
            return super().rows(q, offsets, columns)
        n_samples, pairs = q.shape[0], len(self._pair_joint)
        regressor = self._regressor
        layout = self.layout(regressor.inertial_index, regressor.term_index, columns)
        force = layout.source < 4 * pairs  # m and m c: a uniform force loads no other column
        source, joint, column = layout.source[force], layout.joint[force], layout.column[force]
        R, _, _, u, e = self._geometry(q)
        acc = np.asarray(offsets, dtype=np.float64) @ self._imu_rotation.T  # (m, 3) base frame
        out = np.zeros((acc.shape[0], n_samples, len(self._ids), layout.width))
        for j, a in enumerate(acc):  # a in each body's frame, then per pair
            local = _transpose_times(R, np.broadcast_to(a[:, None, None], (3, *R.shape[2:])))
            local = local[:, self._pair_body]
            values = np.concatenate([(e[0] * local[0] + e[1] * local[1]
                                      + e[2] * local[2])[None], cross(local, u)])  # (4, P, N)
            out[j][:, joint, column] = values.reshape(-1, n_samples)[source].T
        return out

    def _geometry(self, q: FloatArray) -> Geometry:
        """The joints' frames: (3, 3, n, N) rotations R, (3, n, N) origins P and axes Z; per
        pair (joint j, body i below it) u, e (3, P, N) in body i's frame (u = z_j,
        e = z_j × (p_i − p_j) for a revolute joint j; u = 0, e = z_j for a prismatic one). Kept
        for the last :data:`RECENT` position arrays (compared by value)."""
        for key, value in self._recent:
            if key.shape == q.shape and np.array_equal(key, q):
                return value
        R, P, Z = self._frames(q)
        jj, ii = self._pair_joint, self._pair_body
        Ri = R[:, :, ii]
        revolute = self._pair_revolute[:, None]
        Zj = Z[:, jj]
        u = _transpose_times(Ri, np.where(revolute, Zj, 0.0))
        e = _transpose_times(Ri, np.where(revolute, cross(Zj, P[:, ii] - P[:, jj]), Zj))
        geometry: Geometry = (R, P, Z, u, e)
        self._recent = [(q.copy(), geometry), *self._recent[:RECENT - 1]]
        return geometry

    def _rows(self, n_samples: int, R: FloatArray, P: FloatArray, Z: FloatArray,
              u: FloatArray, e: FloatArray, dq: FloatArray, ddq: FloatArray, omega: FloatArray,
              omega_dot: FloatArray, a_origin: FloatArray) -> FloatArray:
        n = len(self._ids)
        values = self._values(n_samples, R, P, Z, u, e, dq, ddq, omega, omega_dot, a_origin)
        out = np.zeros((n_samples, n, n, 10))
        out[:, self._pair_joint, self._pair_body, :] = values.transpose(2, 1, 0)
        return out.reshape(n_samples, n, 10 * n)

    def selected_many(self, q: FloatArray, dq: FloatArray, ddq: FloatArray,
                      bases: list[tuple[FloatArray, FloatArray, FloatArray]],
                      layout: ColumnLayout, friction: dict[str, FloatArray]) -> list[FloatArray]:
        """:meth:`inertial_many` placed straight in the (N, n, len(columns)) rows of
        ``layout``'s standard columns, with the (N, n) ``friction`` columns of its terms: the
        same numbers as the full rows' columns, without the full rows."""
        n_samples = q.shape[0]
        R, P, Z, u, e = self._geometry(q)
        out = []
        for base in bases:
            values = self._values(n_samples, R, P, Z, u, e, dq, ddq, *base)
            rows = np.zeros((n_samples, len(self._ids), layout.width))
            rows[:, layout.joint, layout.column] = values.reshape(-1, n_samples)[layout.source].T
            for term, (joints, columns) in layout.terms.items():
                rows[:, joints, columns] = friction[term][:, joints]
            out.append(rows)
        return out

    def layout(self, inertial_index: NDArray[np.intp], term_index: dict[str, NDArray[np.intp]],
               columns: NDArray[np.intp]) -> ColumnLayout:
        """The :class:`ColumnLayout` of ``columns`` (kept: a limb uses one or two)."""
        key = np.asarray(columns, dtype=np.intp).tobytes()
        if key not in self._layouts:
            self._layouts[key] = ColumnLayout(self._pair_joint, self._pair_body, inertial_index,
                                              term_index, columns)
        return self._layouts[key]

    def _values(self, n_samples: int, R: FloatArray, P: FloatArray, Z: FloatArray,
                u: FloatArray, e: FloatArray, dq: FloatArray, ddq: FloatArray,
                omega: FloatArray, omega_dot: FloatArray, a_origin: FloatArray) -> FloatArray:
        """(10, P, N) each pair's (joint j, body i) row in body i's 10 inertial columns."""
        w_root, dw_root = np.ascontiguousarray(omega.T), np.ascontiguousarray(omega_dot.T)
        r0 = np.broadcast_to(self._root_p[:, None], (3, n_samples))
        acc_root = a_origin.T + cross(dw_root, r0) + cross(w_root, cross(w_root, r0))
        w_all: list[FloatArray] = []
        dw_all: list[FloatArray] = []
        acc_all: list[FloatArray] = []
        for k, parent in enumerate(self._parent_position):
            if parent < 0:
                w_p, dw_p, acc_p, p_p = w_root, dw_root, acc_root, r0
            else:
                w_p, dw_p, acc_p, p_p = w_all[parent], dw_all[parent], acc_all[parent], P[:, parent]
            r = P[:, k] - p_p
            acc = acc_p + cross(dw_p, r) + cross(w_p, cross(w_p, r))
            z_dq = Z[:, k] * dq[:, k]
            if self._revolute[k]:
                w = w_p + z_dq
                dw = dw_p + Z[:, k] * ddq[:, k] + cross(w_p, z_dq)
            else:
                w, dw = w_p, dw_p
                acc = acc + 2.0 * cross(w_p, z_dq) + Z[:, k] * ddq[:, k]
            w_all.append(w)
            dw_all.append(dw)
            acc_all.append(acc)
        ii = self._pair_body  # each body's motion in its frame, then per pair
        w = _transpose_times(R, np.stack(w_all, axis=1))[:, ii]
        dw = _transpose_times(R, np.stack(dw_all, axis=1))[:, ii]
        acc = _transpose_times(R, np.stack(acc_all, axis=1))[:, ii]
        return np.concatenate([
            (e[0] * acc[0] + e[1] * acc[1] + e[2] * acc[2])[None],
            cross(e, dw) + cross(w, cross(w, e)) + cross(acc, u),
            _symmetric(u, dw) - _symmetric(cross(w, u), w),
        ])


__all__ = ["ColumnLayout", "LimbTorqueRows", "cross"]
