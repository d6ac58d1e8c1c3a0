"""Decoupled limb regressors: the inverse-dynamics form and the acceleration-free form.

Decoupling (paper §2). Each limb is a serial chain on the base body. Its joint equations involve
the base only through the base's angular velocity ω, angular acceleration ω̇ and the specific
force f = Rᵀ(p̈ − g) at the base origin; the rest of the robot drops out exactly. We evaluate
them on a pinocchio free-flyer model reduced to the limb (the other limbs locked), with gravity
zero, base velocity (0, ω) and base acceleration (f, ω̇), all in the base frame (Galilean
invariance makes the base's linear velocity irrelevant). The IMU measures at its own point and
in its own frame, so f is moved to the base origin,
``a_origin = a_imu − ω̇×r − ω×(ω×r)``, after rotating every vector into the base frame.

Inverse-dynamics form (Eq. 2/7 and friction Eq. 22): ``H(q, q̇, q̈) δ = τ`` with, per joint k,
the friction columns q̇_k (fv), sgn(q̇_k) (fc), 1 (fo) and q̈_k (rotor inertia ia).

Acceleration-free form (Eq. 16/17). With T the kinetic energy (base translation removed) and V'
the potential of the specific force, ``d/dt (M ν)_limb − ∂L/∂q = τ − friction`` for L = T − V',
ν = (0, ω, q̇). Integrated from the start t0 of a window to t:
``(Mν)(t) − (Mν)(t0) − ∫ ∂L/∂q dt + ∫ friction dt = ∫ τ dt``, which has no q̈. The integrals of
the regressor, of the friction columns and of τ use the same rule (trapezoidal on the sample
stamps); ∫ q̇ dt = Δq, ∫ 1 dt = Δt and ∫ q̈ dt = Δq̇ are used exactly.

Standard parameter vector of a limb: per link base to tip, its 10 inertial parameters
(pinocchio's order, about the joint frame), then its joint's enabled friction terms in the order
fv, fc, fo, ia.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from legid.base_motion import BaseMotion, window_boundaries, window_groups
from legid.errors import ModelError, SignalError
from legid.friction import FrictionModel
from legid.limb_torque_rows import LimbTorqueRows, cross
from legid.model import RobotModel
from legid.schema import (
    INERTIAL_PARAMETER_SUFFIXES,
    inertial_parameter_name,
    joint_parameter_name,
)

if TYPE_CHECKING:
    from legid.uniform_force import UniformForceRows

__all__ = ["DEFAULT_CHUNK", "DEFAULT_WINDOW_S", "BaseMotion", "LimbRegressor", "window_boundaries"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
DEFAULT_CHUNK = 4096
# Acceleration-free window [s]: measured in benchmarks/bench_regressors.py (docs/model.md):
# ≤ 0.1 s loses accuracy, the condition number grows with the window beyond 0.5 s.
DEFAULT_WINDOW_S = 1.0
# Step of the 4th-order central difference of the kinetic energy in q [rad or m]: truncation
# error ~ h⁴/30 ≈ 3e-14 and round-off ~ eps/h ≈ 2e-13, relative to the kinetic energy.
_FD_STEP = 1e-3
_FD_OFFSETS = (-2.0, -1.0, 1.0, 2.0)
_FD_WEIGHTS = (1.0 / 12.0, -8.0 / 12.0, 8.0 / 12.0, -1.0 / 12.0)


def _rebuild_regressor(model: RobotModel, limb: str, friction: FrictionModel, rotation: bool
                       ) -> LimbRegressor:
    return LimbRegressor(model, limb, friction=friction, rotation=rotation)


class LimbRegressor:
    """Regressors of one limb's joint equations on a moving base (paper §2–§3.3).

    Attributes:
        limb: the :class:`legid.model.Limb`.
        friction: the friction model.
        rotation: False to ignore ω and ω̇ (the paper's §2 simplification).
        parameter_names: (p,) standard parameter names, in vector order.
        link_of_parameter: (p,) 1-based link index of each parameter (joint k <-> link k).
        inertial_index, term_index: the standard columns of the (10 n) inertial and of each term.
    """

    def __init__(self, model: RobotModel, limb: str, *, friction: FrictionModel | None = None,
                 rotation: bool = True) -> None:
        self.model = model
        self.limb = model.limb(limb)
        self.friction = friction if friction is not None else FrictionModel()
        self.rotation = rotation
        reduced = model.reduced_free_flyer_model(self.limb.joints)
        reduced.gravity = pin.Motion.Zero()
        self._pin = reduced
        self._data = reduced.createData()
        ids = [reduced.getJointId(name) for name in self.limb.joints]
        self.velocity_indices = np.array([reduced.joints[j].idx_v for j in ids], dtype=np.intp)
        self._inertial_cols = np.concatenate([10 * (j - 1) + np.arange(10) for j in ids])
        self._idx_q = [reduced.joints[j].idx_q for j in ids]
        self._continuous = [reduced.joints[j].nq == 2 for j in ids]
        n = len(ids)
        self.n_joints = n
        terms = self.friction.terms
        names: list[str] = []
        links: list[int] = []
        for k, (joint, link) in enumerate(zip(self.limb.joints, self.limb.links, strict=True)):
            names += [inertial_parameter_name(link, s) for s in INERTIAL_PARAMETER_SUFFIXES]
            names += [joint_parameter_name(joint, s) for s in terms]
            links += [k + 1] * (10 + len(terms))
        self.parameter_names: tuple[str, ...] = tuple(names)
        self.link_of_parameter: IntArray = np.asarray(links, dtype=np.int64)
        per_link = 10 + len(terms)
        self.inertial_index = np.concatenate(
            [k * per_link + np.arange(10) for k in range(n)]
        )
        self.term_index: dict[str, NDArray[np.intp]] = {
            term: np.array([k * per_link + 10 + i for k in range(n)], dtype=np.intp)
            for i, term in enumerate(terms)
        }
        self._imu_rotation = model.imu_rotation_in_base
        self._imu_position = model.imu_position_in_base
        self._uniform: UniformForceRows | None = None
        self._numpy_rows = LimbTorqueRows.of(self)

    def __reduce__(self) -> tuple[object, tuple[RobotModel, str, FrictionModel, bool]]:
        """Pickled as what builds it (the pinocchio models are rebuilt on load)."""
        return (_rebuild_regressor, (self.model, self.limb.name, self.friction, self.rotation))

    @property
    def reduced_model(self) -> pin.Model:
        """The pinocchio free-flyer model reduced to this limb (gravity 0) the calls use."""
        return self._pin

    @property
    def n_parameters(self) -> int:
        """p, the length of the standard parameter vector."""
        return len(self.parameter_names)

    # ------------------------------------------------------------------ inputs
    def check_samples(self, name: str, x: ArrayLike, n_samples: int | None = None) -> FloatArray:
        a = np.asarray(x, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != self.n_joints or (
            n_samples is not None and a.shape[0] != n_samples
        ):
            want = f"({n_samples if n_samples is not None else 'N'}, {self.n_joints})"
            raise SignalError(
                f"limb {self.limb.name}: expected {name} of shape {want} in the joint order "
                f"{self.limb.joints}, found {a.shape}"
            )
        return a

    def configurations(self, q: FloatArray) -> FloatArray:
        """(N, nq) pinocchio configurations: base at identity, limb joints from angles."""
        out = np.zeros((q.shape[0], self._pin.nq))
        out[:, 6] = 1.0
        for k, (iq, cont) in enumerate(zip(self._idx_q, self._continuous, strict=True)):
            if cont:
                out[:, iq], out[:, iq + 1] = np.cos(q[:, k]), np.sin(q[:, k])
            else:
                out[:, iq] = q[:, k]
        return out

    def base_in_base_frame(self, base: BaseMotion) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(ω, ω̇, a_origin), each (N, 3), in the base frame; a_origin is the specific force at
        the base origin [m/s²]. ω and ω̇ are zero when ``rotation`` is False."""
        rot = self._imu_rotation
        f = base.specific_force @ rot.T
        # A still body (ω = ω̇ = 0, ``legid.still_body``): the lever-arm terms are zero.
        still = not (base.angular_velocity.any() or base.angular_acceleration.any())
        if not self.rotation or still:
            zeros = np.zeros_like(f)
            return zeros, zeros.copy(), f
        w = base.angular_velocity @ rot.T
        dw = base.angular_acceleration @ rot.T
        r = np.broadcast_to(self._imu_position[:, None], f.T.shape)
        a_origin = f - (cross(dw.T, r) + cross(w.T, cross(w.T, r))).T
        return w, dw, a_origin

    def _velocity(self, w: FloatArray, dq: FloatArray) -> FloatArray:
        v = np.zeros((dq.shape[0], self._pin.nv))
        v[:, 3:6] = w
        v[:, self.velocity_indices] = dq
        return v

    def _acceleration(self, a_lin: FloatArray, dw: FloatArray, ddq: FloatArray) -> FloatArray:
        a = np.zeros((ddq.shape[0], self._pin.nv))
        a[:, 0:3] = a_lin
        a[:, 3:6] = dw
        a[:, self.velocity_indices] = ddq
        return a

    def _torque_rows(self, qp: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
        """(N, n, 10 n) inertial regressor rows of the limb joints."""
        model, data = self._pin, self._data
        full = np.empty((qp.shape[0], self._pin.nv, 10 * (model.njoints - 1)))
        for i in range(qp.shape[0]):
            full[i] = pin.computeJointTorqueRegressor(model, data, qp[i], v[i], a[i])
        return full[:, self.velocity_indices][:, :, self._inertial_cols]

    def _limb_rows(self, q: FloatArray, w: FloatArray, dw: FloatArray, a_lin: FloatArray,
                   dq: FloatArray, ddq: FloatArray) -> FloatArray:
        """(N, n, 10 n) inertial rows, base at rest in translation (ω ``w``, ω̇ ``dw``, origin
        acceleration ``a_lin``, base frame): numpy (``legid.limb_torque_rows``), else pinocchio
        sample by sample."""
        if self._numpy_rows is not None:
            return self._numpy_rows.inertial(q, dq, ddq, w, dw, a_lin)
        return self._torque_rows(self.configurations(q), self._velocity(w, dq),
                                 self._acceleration(a_lin, dw, ddq))

    def _assemble(self, inertial: FloatArray, columns: Mapping[str, FloatArray]) -> FloatArray:
        """Place (N, n, 10n) inertial rows and per-joint (N, n) friction columns in (N, n, p)."""
        n_samples = inertial.shape[0]
        out = np.zeros((n_samples, self.n_joints, self.n_parameters))
        out[:, :, self.inertial_index] = inertial
        diag = np.arange(self.n_joints)
        for term, index in self.term_index.items():
            if term in columns:
                out[:, diag, index] = columns[term]
        return out

    def specific_force_rows(self, q: ArrayLike, offsets: FloatArray,
                            columns: NDArray[np.intp] | None = None) -> FloatArray:
        """(m, N, n, p or len(columns)): ``H(f + b) − H(f)`` of :meth:`inverse_dynamics` per
        (m, 3) specific-force offset b (IMU axes), from the kinematics: ``legid.uniform_force``."""
        from legid.uniform_force import UniformForceRows

        if self._uniform is None:
            self._uniform = self._numpy_rows or UniformForceRows(self)
        return self._uniform.rows(self.check_samples("q", q), offsets, columns)

    # ------------------------------------------------------------------ forms
    def inverse_dynamics(
        self, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike, base: BaseMotion
    ) -> FloatArray:
        """(N, n, p) inverse-dynamics rows H with ``H @ δ = τ`` of (N, n) joint positions
        [rad], velocities [rad/s], accelerations [rad/s²] (limb order) on N samples of base
        motion (IMU frame)."""
        return self.inverse_dynamics_many(q, dq, ddq, [base])[0]

    def inverse_dynamics_many(self, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike,
                              bases: list[BaseMotion], columns: NDArray[np.intp] | None = None
                              ) -> list[FloatArray]:
        """:meth:`inverse_dynamics` for several base motions, one joint motion (the limb's
        kinematics computed once); ``columns``: of these standard columns only."""
        q_ = self.check_samples("q", q)
        n = q_.shape[0]
        dq_, ddq_ = self.check_samples("dq", dq, n), self.check_samples("ddq", ddq, n)
        for base in bases:
            self._check_base(base, n)
        motions = [self.base_in_base_frame(base) for base in bases]
        terms: dict[str, FloatArray] = {"fv": dq_, "fc": np.sign(dq_), "fo": np.ones_like(dq_),
                                        "ia": ddq_}
        if self._numpy_rows is not None and columns is not None:  # the columns placed directly
            layout = self._numpy_rows.layout(self.inertial_index, self.term_index, columns)
            return self._numpy_rows.selected_many(q_, dq_, ddq_, motions, layout, terms)
        if self._numpy_rows is not None:
            inertial = self._numpy_rows.inertial_many(q_, dq_, ddq_, motions)
        else:
            inertial = [self._limb_rows(q_, w, dw, a0, dq_, ddq_) for w, dw, a0 in motions]
        rows = [self._assemble(part, terms) for part in inertial]
        return rows if columns is None else [part[..., columns] for part in rows]

    def momentum(self, q: ArrayLike, dq: ArrayLike, base: BaseMotion) -> FloatArray:
        """Generalized-momentum regressor: rows of ``(M ν)_limb`` with ν = (0, ω, q̇).

        Returns (N, n, p); the ``ia`` column is q̇ (rotor momentum), other friction columns 0.
        """
        q_ = self.check_samples("q", q)
        n = q_.shape[0]
        dq_ = self.check_samples("dq", dq, n)
        self._check_base(base, n)
        w, _, _ = self.base_in_base_frame(base)
        zero = np.zeros_like(w)
        inertial = self._limb_rows(q_, zero, w, zero, np.zeros_like(dq_), dq_)
        return self._assemble(inertial, {"ia": dq_})

    def lagrangian_gradient(self, q: ArrayLike, dq: ArrayLike, base: BaseMotion) -> FloatArray:
        """Regressor of ∂L/∂q = ∂T/∂q − ∂V'/∂q (= Cᵀν − G), no acceleration needed.

        ∂T/∂q is a 4th-order central difference of pinocchio's kinetic-energy regressor in each
        limb coordinate; ∂V'/∂q is the static regressor under the specific force at the origin.

        Returns (N, n, p); friction columns are 0.
        """
        q_ = self.check_samples("q", q)
        n = q_.shape[0]
        dq_ = self.check_samples("dq", dq, n)
        self._check_base(base, n)
        w, _, a0 = self.base_in_base_frame(base)
        model, data = self._pin, self._data
        nu = self._velocity(w, dq_)
        gravity = self._limb_rows(q_, np.zeros_like(a0), np.zeros_like(a0), a0,
                                  np.zeros_like(q_), np.zeros_like(q_))
        stencil = []
        for k in range(self.n_joints):
            for offset in _FD_OFFSETS:
                shifted = q_.copy()
                shifted[:, k] += offset * _FD_STEP
                stencil.append(self.configurations(shifted))
        n_cols = 10 * (model.njoints - 1)
        energy = np.empty((len(stencil), n, n_cols))
        for i in range(n):
            for s, qs in enumerate(stencil):
                energy[s, i] = pin.computeKineticEnergyRegressor(model, data, qs[i], nu[i])
        weights = np.asarray(_FD_WEIGHTS) / _FD_STEP
        energy = energy.reshape(self.n_joints, len(_FD_OFFSETS), n, n_cols)
        d_energy = np.einsum("s,ksnc->nkc", weights, energy)[:, :, self._inertial_cols]
        return self._assemble(d_energy - gravity, {})

    def acceleration_free(self, t_s: ArrayLike, q: ArrayLike, dq: ArrayLike, tau: ArrayLike,
                          base: BaseMotion, *, window_s: float
                          ) -> tuple[FloatArray, FloatArray]:
        """Integrated acceleration-free rows ``K δ = ∫τ dt`` on windows (Eq. 17).

        Args:
            t_s: (N,) sample times [s].
            q, dq, tau: (N, n) joint positions [rad], velocities [rad/s], torques [N·m].
            base: N samples of base motion (IMU frame).
            window_s: window length [s]; t0 is reset at every window start
                (:func:`window_boundaries`).
        Returns:
            K (N − 1, n, p) and ∫τ (N − 1, n) [N·m·s]; row r belongs to sample r + 1, integrated
            from the start of its window.
        """
        parts = list(self.iter_acceleration_free(t_s, q, dq, tau, base, window_s=window_s))
        return (np.concatenate([p[1] for p in parts]), np.concatenate([p[2] for p in parts]))

    # ------------------------------------------------------------------ streaming
    def iter_inverse_dynamics(self, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike,
                              base: BaseMotion, *, chunk: int = DEFAULT_CHUNK
                              ) -> Iterator[tuple[slice, FloatArray]]:
        """Yield (sample slice, (len, n, p) rows) of :meth:`inverse_dynamics` in chunks."""
        q_ = self.check_samples("q", q)
        n = q_.shape[0]
        dq_, ddq_ = self.check_samples("dq", dq, n), self.check_samples("ddq", ddq, n)
        self._check_base(base, n)
        for start in range(0, n, max(int(chunk), 1)):
            s = slice(start, min(start + int(chunk), n))
            yield s, self.inverse_dynamics(q_[s], dq_[s], ddq_[s], base.take(s))

    def integration_inputs(
        self, t_s: ArrayLike, q: ArrayLike, dq: ArrayLike, tau: ArrayLike, base: BaseMotion
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Checked (N,) times and (N, n) q, q̇, τ of the acceleration-free forms."""
        t = np.asarray(t_s, dtype=np.float64)
        q_ = self.check_samples("q", q)
        n = q_.shape[0]
        dq_, tau_ = self.check_samples("dq", dq, n), self.check_samples("tau", tau, n)
        self._check_base(base, n)
        if t.shape != (n,):
            raise SignalError(f"expected {n} sample times, found shape {t.shape}")
        return t, q_, dq_, tau_

    def iter_acceleration_free(
        self,
        t_s: ArrayLike,
        q: ArrayLike,
        dq: ArrayLike,
        tau: ArrayLike,
        base: BaseMotion,
        *,
        window_s: float,
        chunk: int = DEFAULT_CHUNK,
    ) -> Iterator[tuple[slice, FloatArray, FloatArray]]:
        """Yield (row slice, K, ∫τ) of :meth:`acceleration_free`, whole windows per chunk."""
        t, q_, dq_, tau_ = self.integration_inputs(t_s, q, dq, tau, base)
        bounds = window_boundaries(t, window_s)
        for w, last in window_groups(bounds, chunk):
            s = slice(int(bounds[w]), int(bounds[last]) + 1)
            k_rows, y_rows = self._integrate(
                t[s], q_[s], dq_[s], tau_[s], base.take(s), bounds[w:last + 1] - bounds[w]
            )
            yield slice(int(bounds[w]), int(bounds[last])), k_rows, y_rows

    def iter_discrete_momentum(self, t_s: ArrayLike, q: ArrayLike, dq: ArrayLike, tau: ArrayLike,
                               base: BaseMotion, *, window_s: float, chunk: int = DEFAULT_CHUNK,
                               columns: NDArray[np.intp] | None = None
                               ) -> Iterator[tuple[slice, FloatArray, FloatArray]]:
        """The acceleration-free form for backward-difference velocities, as
        :meth:`iter_acceleration_free` yields: see :func:`legid.discrete_momentum.rows`."""
        from legid.discrete_momentum import rows

        inputs = self.integration_inputs(t_s, q, dq, tau, base)
        return rows(self, *inputs, base, window_s=window_s, chunk=chunk, columns=columns)

    def _integrate(
        self,
        t: FloatArray,
        q: FloatArray,
        dq: FloatArray,
        tau: FloatArray,
        base: BaseMotion,
        bounds: NDArray[np.intp],
    ) -> tuple[FloatArray, FloatArray]:
        """Acceleration-free rows of consecutive windows of one chunk (bounds local)."""
        momentum = self.momentum(q, dq, base)
        integrand = -self.lagrangian_gradient(q, dq, base)
        sgn = np.sign(dq)
        if "fc" in self.term_index:
            integrand[:, np.arange(self.n_joints), self.term_index["fc"]] = sgn
        half_dt = 0.5 * np.diff(t)
        k_steps = half_dt[:, None, None] * (integrand[1:] + integrand[:-1])
        y_steps = half_dt[:, None] * (tau[1:] + tau[:-1])
        k_rows = np.empty_like(k_steps)
        y_rows = np.empty_like(y_steps)
        diag = np.arange(self.n_joints)
        for b0, b1 in itertools.pairwise(bounds):
            rows = slice(int(b0), int(b1))
            samples = slice(int(b0) + 1, int(b1) + 1)
            k_rows[rows] = np.cumsum(k_steps[rows], axis=0) + momentum[samples] - momentum[b0]
            y_rows[rows] = np.cumsum(y_steps[rows], axis=0)
            if "fv" in self.term_index:
                k_rows[rows][:, diag, self.term_index["fv"]] = q[samples] - q[b0]
            if "fo" in self.term_index:
                k_rows[rows][:, diag, self.term_index["fo"]] = (t[samples] - t[b0])[:, None]
        return k_rows, y_rows

    # ------------------------------------------------------------------ foot kinematics
    def foot_kinematics(
        self,
        q: ArrayLike,
        point: ArrayLike = (0.0, 0.0, 0.0),
        *,
        offset_in_base: ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Position (N, 3) [m] and translational Jacobian (N, 3, n) [m/rad] of a foot point, in
        the base frame: see :func:`legid.foot_kinematics.foot_kinematics`."""
        from legid.foot_kinematics import foot_kinematics

        return foot_kinematics(self, q, point, offset_in_base=offset_in_base)

    # ------------------------------------------------------------------ parameters
    def true_parameters(self, truth: Mapping[str, float] | None = None) -> FloatArray:
        """(p,) the standard parameter vector from ``truth`` (default: the URDF's values)."""
        source = truth if truth is not None else self.model.standard_parameters()
        missing = [name for name in self.parameter_names if name not in source]
        if missing:
            raise ModelError(
                f"limb {self.limb.name}: true values lack {len(missing)} parameters "
                f"(first: {missing[:3]}); expected every name of parameter_names"
            )
        return np.array([float(source[name]) for name in self.parameter_names])

    def _check_base(self, base: BaseMotion, n: int) -> None:
        if len(base) != n:
            raise SignalError(f"limb {self.limb.name}: expected {n} base-motion samples, "
                              f"found {len(base)}")
