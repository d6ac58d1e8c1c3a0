"""The rows of the IMU-bias re-runs (``legid.imu_bias``), made from the measured ones.

Each shift of the body's motion by one IMU bias has its own accumulators (:class:`Variant`).
Evaluated anew, its rows cost one regressor evaluation per sample and shift in each row form.
Two exact identities (to round-off) leave one evaluation per gyro shift and sample:

- **Accelerometer.** The rows are affine in the specific force: ``H(f + b) = H(f) + G(q) b``
  with G from the kinematics alone (``LimbRegressor.specific_force_rows``), and the
  acceleration-free rows change by G's windowed integral
  (``discrete_momentum.specific_force_offsets``). No evaluation.
- **Gyro**, with backward-difference velocities (the discrete-momentum rows). The rows are
  affine in the accelerations, and a gyro shift moves ω (and the IMU lever arm's ω×(ω×r)),
  no acceleration input; so ``H(ω + b) − H(ω)`` at a sample is the same whatever the
  accelerations, and the discrete-momentum term ``dt·H(q, q̇, Δq̇/dt; ω + b)`` (evaluated)
  gives the inverse-dynamics row of the same sample as ``H_id(ω) + (T(ω + b) − T(ω)) / dt``.
  The samples of the acceleration-free windows get their shifted inverse-dynamics rows that
  way (:meth:`ShiftedRows.prepare` finds them; the measured rows are kept for them within
  :data:`STORE_BYTES`, else evaluated again); the other samples are evaluated.

Only the estimates of the shifted re-runs are used (not their batches), so the order their
rows arrive in does not matter; the measured rows keep theirs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from legid.accel_bias import WideColumns
from legid.blocks import Block
from legid.discrete_momentum import (
    SpanInputs,
    batched_step_terms,
    specific_force_offsets,
    step_terms,
    windowed_sums,
)
from legid.identification import LimbAccumulator, MethodResult
from legid.imu_bias import ImuBiasShift
from legid.limb_dynamics import LimbDynamics
from legid.methods import Form
from legid.options import CHUNK_SAMPLES, MethodName
from legid.regressors import BaseMotion, window_boundaries
from legid.sample_selection import window_rows

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Largest store (bytes, per limb and block) of the measured inverse-dynamics rows of the
#: acceleration-free samples, kept for the gyro re-runs; beyond it they are evaluated again.
STORE_BYTES = 256 * 2**20


@dataclass
class Variant:
    """Accumulators of one version of the body's motion: as measured (``shift`` None), or
    shifted by one IMU bias; one accumulator per row form the methods need."""

    shift: ImuBiasShift | None
    accumulators: dict[Form, LimbAccumulator]

    def shifted(self, motion: BaseMotion) -> BaseMotion:
        return motion if self.shift is None else self.shift.apply(motion)


def _identity(rows: ArrayLike) -> FloatArray:
    return np.asarray(rows, dtype=np.float64)


class ShiftedRows:
    """Feeds one limb's variants (``variants[0]`` the measured motion) their rows.

    Args:
        dynamics: the limb's equations with its base parameters.
        variants: the measured motion first, then the shifts.
        backward_velocity: the acceleration-free rows are the discrete-momentum ones.
        wide: every variant's rows are widened with the specific-force columns
            (``legid.accel_bias``; no accelerometer shift is then among the variants).
    """

    def __init__(self, dynamics: LimbDynamics, variants: list[Variant], *,
                 backward_velocity: bool, wide: WideColumns | None = None) -> None:
        self.dynamics = dynamics
        self.nominal = variants[0]
        self.wide = wide
        self.added = [v for v in variants[1:] if v.shift is not None
                      and v.shift.specific_force_offset() is not None]
        base = dynamics.base
        self._force_columns = (base.independent if wide is None
                               else base.independent[wide.force])
        self.offsets = (np.eye(3) if wide is not None else np.array(
            [v.shift.specific_force_offset() for v in self.added if v.shift is not None]
        ).reshape(-1, 3))
        self.gyro = [v for v in variants[1:] if v not in self.added]
        self.backward_velocity = backward_velocity
        both = {"inverse_dynamics", "acceleration_free"} <= set(self.nominal.accumulators)
        self.share = bool(self.gyro) and backward_velocity and both
        self._covered: BoolArray | None = None
        self._store: FloatArray | None = None
        self._rows: BoolArray | None = None

    def prepare(self, block: Block, kept: BoolArray, rows: BoolArray, spans: list[slice],
                window_s: float) -> None:
        """Before the block's inverse-dynamics rows: the samples (``kept`` (L,), those the
        inverse-dynamics pass adds; ``rows`` (L, n) its rows per joint) whose shifted rows
        come from the acceleration-free ``spans``."""
        self._covered, self._store, self._rows = None, None, rows
        if not self.share:
            return
        covered = np.zeros(kept.shape[0], dtype=bool)
        for span in spans:
            bounds = window_boundaries(block.signals.t_s[span], window_s)
            covered[span.start + int(bounds[0]):span.start + int(bounds[-1])] = True
        self._covered = covered & kept
        n, n_b = len(self.dynamics.columns), len(self.dynamics.base.names)
        if kept.shape[0] * n * n_b * 8 <= STORE_BYTES:
            self._store = np.empty((kept.shape[0], n, n_b))

    def rows(self, block: Block, idx: IntArray, variant: Variant) -> FloatArray:
        """(K, n, n_b) base rows of ``variant`` at the block's local samples ``idx``."""
        motion = variant.shifted(self.dynamics.motion.motion(block.signals, idx))
        return self.dynamics.base_rows(block.signals, idx, motion)

    def force_rows(self, block: Block, idx: IntArray) -> FloatArray:
        """(3, K, n, s) the base rows' change per unit specific force along each IMU axis at
        the block's local samples ``idx``, on the columns a uniform force acts on
        (``WideColumns.force``)."""
        assert self.wide is not None
        q = self.dynamics.joint_signals(block.signals, idx)[0]
        return self.dynamics.regressor.specific_force_rows(q, np.eye(3), self._force_columns)

    def bias_torques(self, block: Block, idx: IntArray,
                     results: Mapping[MethodName, MethodResult],
                     used: Mapping[MethodName, FloatArray]) -> dict[str, FloatArray]:
        """Per method whose rows had an accelerometer bias b̂ (``used``) taken out,
        ``Σ_k b̂_k G_k θ̂`` (K, n) at the local samples ``idx``: the bias's share of the
        measured-motion prediction, taken out of the held-out predictions of this log only."""
        if self.wide is None or not any(np.any(b) for b in used.values()):
            return {}
        G, force = self.force_rows(block, idx), self.wide.force
        return {name: np.tensordot(b, G, axes=1) @ results[name].fitted_parameters[force]
                for name, b in used.items() if np.any(b)}

    def _widen(self, W: FloatArray, G: FloatArray | None) -> FloatArray:
        if self.wide is None:
            return W
        assert G is not None
        return self.wide.widen(W, G)

    def add_inverse_dynamics(self, block: Block, idx: IntArray, W_b: FloatArray,
                             tau: FloatArray, mask: BoolArray,
                             G: FloatArray | None = None) -> None:
        """The shifted inverse-dynamics rows of the kept samples ``idx`` (``W_b`` their measured
        rows, ``tau`` (K, n) their torques, ``mask`` (K, n) the joints' rows kept; ``G`` their
        :meth:`force_rows` when widened), but those :meth:`integrate` adds."""
        if idx.size == 0:
            return
        if self.added:
            q = self.dynamics.joint_signals(block.signals, idx)[0]
            change = self.dynamics.regressor.specific_force_rows(
                q, self.offsets, self.dynamics.base.independent)
            for j, variant in enumerate(self.added):
                variant.accumulators["inverse_dynamics"].add(W_b + change[j], tau, mask=mask)
        here = np.ones(idx.size, dtype=bool)
        if self._covered is not None:
            deferred = self._covered[idx]
            if self._store is not None:
                self._store[idx[deferred]] = W_b[deferred]
            here = ~deferred
        if here.any() and self.gyro:
            dynamics, sub = self.dynamics, idx[here]
            q, dq, ddq, _ = dynamics.joint_signals(block.signals, sub)
            motion = dynamics.motion.motion(block.signals, sub)
            rows = dynamics.regressor.inverse_dynamics_many(
                q, dq, ddq, [variant.shifted(motion) for variant in self.gyro])
            G_here = None if G is None else G[:, here]
            for variant, H in zip(self.gyro, rows, strict=True):
                variant.accumulators["inverse_dynamics"].add(
                    self._widen(dynamics.base.reduce(H), G_here), tau[here], mask=mask[here])

    def integrate_spans(self, block: Block, spans: list[slice], moving: BoolArray,
                        window_s: float) -> None:
        """:meth:`integrate` of every span in order (``moving`` (L, n) of the whole block);
        with backward-difference velocities and nothing deferred to them, the rows of
        consecutive spans' window groups evaluated together (``batched_step_terms``)."""
        if self.share or not self.backward_velocity:
            for span in spans:
                self.integrate(block, span, moving[span], window_s)
            return
        dynamics, regressor = self.dynamics, self.dynamics.regressor
        evaluated = [self.nominal, *self.gyro]
        inputs: list[SpanInputs] = []
        valid: list[BoolArray] = []
        for span in spans:
            q, dq, _, tau = dynamics.joint_signals(block.signals, span)
            t_s = block.signals.t_s[span]
            motion = dynamics.motion.motion(block.signals, span)
            inputs.append((*regressor.integration_inputs(t_s, q, dq, tau, motion),
                           [v.shifted(motion) for v in evaluated]))
            valid.append(window_rows(moving[span], window_boundaries(t_s, window_s)))
        for i, k, bounds, terms, torques, dK in batched_step_terms(
                regressor, inputs, window_s=window_s, chunk=CHUNK_SAMPLES,
                columns=dynamics.base.independent, offsets=self.offsets,
                force_columns=self._force_columns):
            mask = valid[i][k]
            some = mask.any(axis=1)
            Y = windowed_sums(torques, bounds)
            K = [windowed_sums(T, bounds) for T in terms]
            for variant, K_rows in zip(evaluated, K, strict=True):
                if some.any():
                    variant.accumulators["acceleration_free"].add(
                        self._widen(K_rows[some], None if dK is None else dK[:, some]),
                        Y[some], mask=mask[some])
            self._add_offsets(dK, K[0], Y, mask)

    def integrate(self, block: Block, span: slice, moving: BoolArray, window_s: float) -> None:
        """Every variant's acceleration-free rows of ``span`` (local samples; joint s's rows
        where its window's samples all have ``moving`` (len, n) true), and the shifted
        inverse-dynamics rows :meth:`prepare` deferred to them."""
        dynamics = self.dynamics
        regressor = dynamics.regressor
        q, dq, _, tau = dynamics.joint_signals(block.signals, span)
        t_s = block.signals.t_s[span]
        motion = dynamics.motion.motion(block.signals, span)
        reduce: Callable[[ArrayLike], FloatArray] = dynamics.base.reduce
        changes = specific_force_offsets(regressor, t_s, q, self.offsets, window_s=window_s,
                                         chunk=CHUNK_SAMPLES,
                                         trapezoid=not self.backward_velocity,
                                         columns=self._force_columns)
        evaluated = [self.nominal, *self.gyro]
        valid = window_rows(moving, window_boundaries(t_s, window_s))
        independent = dynamics.base.independent  # the base columns, evaluated alone
        if not self.share:
            if self.backward_velocity:
                streams = [regressor.iter_discrete_momentum(
                    t_s, q, dq, tau, v.shifted(motion), window_s=window_s, chunk=CHUNK_SAMPLES,
                    columns=independent) for v in evaluated]
                reduce = _identity
            else:
                streams = [regressor.iter_acceleration_free(
                    t_s, q, dq, tau, v.shifted(motion), window_s=window_s, chunk=CHUNK_SAMPLES)
                    for v in evaluated]
            for parts in zip(*streams, strict=True):
                mask = valid[parts[0][0]]
                some = mask.any(axis=1)
                dK = next(changes)[1] if len(self.offsets) else None
                for variant, (_, K_rows, Y_rows) in zip(evaluated, parts, strict=True):
                    if some.any():
                        variant.accumulators["acceleration_free"].add(
                            self._widen(reduce(K_rows[some]),
                                        None if dK is None else dK[:, some]),
                            Y_rows[some], mask=mask[some])
                self._add_offsets(dK, reduce(parts[0][1]), parts[0][2], mask)
            return
        assert self._covered is not None
        terms = step_terms(regressor, t_s, q, dq, tau, [v.shifted(motion) for v in evaluated],
                           window_s=window_s, chunk=CHUNK_SAMPLES, columns=independent)
        tau_all = block.signals.tau[:, dynamics.columns]
        dt_all = np.diff(t_s)
        for k, bounds, T_all, T_tau in terms:
            T0 = T_all[0]  # the base columns: a choice of columns commutes with the sums
            Y = windowed_sums(T_tau, bounds)
            K0 = windowed_sums(T0, bounds)
            mask = valid[k]
            some = mask.any(axis=1)
            dK = next(changes)[1] if len(self.offsets) else None
            dK_some = None if dK is None else dK[:, some]
            if some.any():
                self.nominal.accumulators["acceleration_free"].add(
                    self._widen(K0[some], dK_some), Y[some], mask=mask[some])
            self._add_offsets(dK, K0, Y, mask)
            local = span.start + np.arange(k.start, k.stop)
            pick = self._covered[local]
            deferred = local[pick]
            W0 = (self._store[deferred] if self._store is not None
                  else self.rows(block, deferred, self.nominal))
            dt = dt_all[k][pick][:, None, None]
            G_def = (self.force_rows(block, deferred) if self.wide is not None and deferred.size
                     else None)
            for variant, T in zip(self.gyro, T_all[1:], strict=True):
                if some.any():
                    variant.accumulators["acceleration_free"].add(
                        self._widen(windowed_sums(T, bounds)[some], dK_some), Y[some],
                        mask=mask[some])
                if deferred.size:
                    assert self._rows is not None
                    W = W0 + (T[pick] - T0[pick]) / dt
                    variant.accumulators["inverse_dynamics"].add(
                        self._widen(W, G_def), tau_all[deferred], mask=self._rows[deferred])

    def _add_offsets(self, dK: FloatArray | None, K_b: FloatArray,
                     Y: FloatArray, mask: BoolArray) -> None:
        if not self.added or dK is None:
            return
        some = mask.any(axis=1)
        if not some.any():
            return
        for j, variant in enumerate(self.added):
            variant.accumulators["acceleration_free"].add(K_b[some] + dK[j][some], Y[some],
                                                          mask=mask[some])


__all__ = ["STORE_BYTES", "ShiftedRows", "Variant"]
