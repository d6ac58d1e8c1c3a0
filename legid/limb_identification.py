"""One limb's identification, fed block by block: regressor rows → accumulators → solve → validate.

:class:`LimbIdentifier` is fed the blocks of the log in order (``legid.blocks``; a whole log is
one block). The identification part's rows go into one accumulator per row form the methods
need (``legid.methods``), and — with ``imu_bias_std`` — into one more set per IMU-bias shift
(``legid.imu_bias``); once the identification part is complete the methods solve, and the
held-out part's squared torques and prediction errors are summed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from legid.accel_bias import BiasEstimate, WideColumns
from legid.analysis import LimbAnalysis, MethodOutcome, Setup
from legid.blocks import Block, acceleration_free_segments
from legid.encoder_noise import error_rows
from legid.errors import IdentificationError
from legid.identification import LimbAccumulator, MethodResult, predict
from legid.imu_bias import ImuBiasShift, bias_shifts
from legid.limb_dynamics import LimbDynamics, RowCache, chunks
from legid.methods import METHODS, forms
from legid.options import CHUNK_SAMPLES, METHOD_NAMES, AccelBiasMode, MethodName
from legid.regressors import DEFAULT_WINDOW_S, window_boundaries
from legid.sample_selection import Levels, SelectionLevel, usable_samples
from legid.signals import FilterSettings
from legid.torque_noise import at_noise_floor, floor_warning
from legid.variant_rows import ShiftedRows, Variant
from legid.variant_solve import limb_prior, solve_variants, solve_wide

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Held-out torque RMS error above this fraction of the joint's torque RMS gets a warning.
POOR_HOLDOUT_FRACTION = 0.1
#: Whether the acceleration-free rows follow each joint's own moving samples (joint s's rows
#: where joint s moves over the whole window) or the samples where every joint's row is
#: selected, at the limb's own level (``every_level``). Measured (``docs/methods.md``): per-joint
#: windows lose the form's exactness on ideal logs; off.
ACCELERATION_FREE_PER_JOINT = False
#: Shortest run of moving samples the acceleration-free form integrates over [s].
MIN_SEGMENT_S = 0.05
#: Every how many samples the encoder's error rows are evaluated: their Gram is a sum of a smooth
#: function of the trajectory. With :data:`ERROR_VELOCITY_TERMS` off, against every sample with
#: both terms, direct's estimates move by 0.008 standard error and its standard errors by 0.5 % on
#: a 10 s realistic hang log (``tests/test_encoder_noise.py``), for a sixteenth of the cost.
ERROR_ROW_STRIDE = 16
#: Whether the encoder's error in q̇ enters the error rows besides its error in q̈ (two more
#: regressor evaluations per joint). The q̇ error of a 19-bit encoder through the filter
#: (~2e-4 rad/s) moves torques ~100× less than its q̈ error (see :data:`ERROR_ROW_STRIDE`).
ERROR_VELOCITY_TERMS = False


class LimbIdentifier:
    """One limb's analysis, fed the blocks of the log in order (:meth:`feed`), then
    :meth:`result`.

    Args:
        setup: what the analysis fixed.
        dynamics: the limb's equations with its base parameters.
        warnings: what was noticed about the limb before.
        cache: where to keep the rows evaluated, for every-sample predictions (a whole log only).
        deferred: only accumulate (a log of several pooled, ``legid.pooled``): the held-out
            rows go into :attr:`holdout` instead of being predicted, and :meth:`finish` hands
            over the results solved from every log's accumulators.
        level: how strictly its rows are selected, one level or one per joint
            (``legid.sample_selection``).
        every_level: the level of the acceleration-free rows (the samples where every joint's
            row is selected at it).
    """

    def __init__(self, setup: Setup, dynamics: LimbDynamics, *,
                 warnings: tuple[str, ...] = (), cache: RowCache | None = None,
                 deferred: bool = False, level: Levels = "margin",
                 every_level: SelectionLevel = "margin") -> None:
        self.setup, self.dynamics = setup, dynamics
        self.limb = dynamics.limb
        self.warnings: list[str] = list(warnings)
        options = setup.options
        n, p = len(self.limb.joints), len(dynamics.base.names)
        needed = forms(options.methods)
        shifts: list[ImuBiasShift | None] = [None]
        imu = options.use_imu and setup.log.has_imu
        self.accel_sigma = options.imu_bias_std[1] if options.imu_bias_std else None
        # The accelerometer's bias: from the wide rows (``legid.accel_bias``), estimated or
        # propagated; several pooled logs (``deferred``) keep one shifted run per axis.
        self.wide: WideColumns | None = None
        # Without an IMU, "on" estimates the base's tilt from the upright model (a mount tilt).
        if not deferred and (options.accel_bias == "on" or (imu and self.accel_sigma)):
            self.wide = WideColumns.of(dynamics.base)
        if imu:
            # A still body's model takes ω = 0 whatever the gyro reads: only the
            # accelerometer's bias (in the whole-log mean) moves its estimates.
            shifts += [shift for shift in bias_shifts(options.imu_bias_std)
                       if (not setup.motion.still or shift.sensor == "accelerometer")
                       and not (self.wide is not None and shift.sensor == "accelerometer")]
        # The shifted runs give estimates only (``solve_variants``): no batches.
        width = p if self.wide is None else self.wide.n_wide
        self.variants = [Variant(shift, {form: LimbAccumulator(n, width, batches=shift is None)
                                         for form in needed}) for shift in shifts]
        self.shifted = ShiftedRows(dynamics, self.variants, wide=self.wide,
                                   backward_velocity=setup.backward_velocity)
        self.accel_bias: dict[str, BiasEstimate] = {}
        self._bias_used: dict[MethodName, FloatArray] = {}
        self.prior: FloatArray | None = None
        if "consistent" in options.methods:
            self.prior = limb_prior(setup, dynamics)
        self.variance: FloatArray | None = None
        corrects = any(METHODS[m].corrects_errors_in_variables for m in options.methods)
        if corrects and setup.encoder is not None:
            variance = setup.encoder.variance[dynamics.columns]
            self.variance = variance if np.any(variance > 0) else None
        self.cache = cache
        self.results: dict[MethodName, MethodResult] | None = None
        self._carry: int | None = None  # global start of an open acceleration-free run's rest
        self._moving = np.zeros(n, dtype=np.int64)  # rows kept per joint
        self._tau_sq = np.zeros(n)
        self._error_sq: dict[str, FloatArray] = {}
        self._n_holdout = np.zeros(n, dtype=np.int64)  # held-out rows kept per joint
        self.deferred = deferred
        self.level: Levels = level
        self.every_level: SelectionLevel = every_level
        self._tau_sq_all = np.zeros(n)
        self._error_sq_all: dict[str, FloatArray] = {}
        self._n_holdout_all = 0
        self.holdout = LimbAccumulator(n, p) if deferred else None
        self.friction_offset: dict[str, object] | None = None  # legid.friction_offset's test
        #: The accelerometer-bias mode the limb is solved with; with :attr:`awaits_mode` its
        #: held-out rows wait, once solved, for :meth:`decide` (the limbs' b̂ compared).
        self.mode: AccelBiasMode = options.accel_bias
        self.awaits_mode = False
        self._pending: tuple[Block, BoolArray, int, int] | None = None

    # ------------------------------------------------------------------ feeding
    def feed(self, block: Block) -> None:
        """Add the block's core (blocks in order, each core starting at a multiple of
        :data:`CHUNK_SAMPLES`)."""
        setup = self.setup
        if self.awaiting:
            raise RuntimeError(f"limb {self.limb.name}: fed a block before decide()")
        g0, g1 = block.global_core
        if g0 % CHUNK_SAMPLES:
            raise IdentificationError(
                f"block core starts at sample {g0}, expected a multiple of {CHUNK_SAMPLES}"
            )
        moving = usable_samples(block.signals, self.dynamics.columns, limb=self.limb.name,
                                options=setup.options, rate_hz=setup.rate_hz, level=self.level)
        self._moving += moving[block.core].sum(axis=0)
        ident_end = min(g1, setup.n_identification)
        if g0 < ident_end:
            spans, free_moving = self._acceleration_free_spans(block, moving)
            kept = np.asarray(moving.any(axis=1))
            kept[:g0 - block.offset] = False
            kept[ident_end - block.offset:] = False
            window_s = setup.options.window_s or DEFAULT_WINDOW_S
            self.shifted.prepare(block, kept, moving, spans, window_s)
            self._add_inverse_dynamics(block, moving, g0, ident_end)
            self.shifted.integrate_spans(block, spans, free_moving, window_s)
        if g1 >= setup.n_identification and self.results is None and not self.deferred:
            self.results = self._solve()
            if self.awaits_mode:  # the held-out rows wait for the limbs' b̂ compared
                self._pending = (block, moving, max(g0, setup.n_identification), g1)
                return
        if g1 > setup.n_identification:
            self._add_holdout(block, moving, max(g0, setup.n_identification), g1)

    def bias_torques(self, block: Block, idx: IntArray) -> dict[str, FloatArray]:
        """Per method that took out a bias b̂: its (K, n) torque [N·m] at local samples ``idx``."""
        assert self.results is not None
        return self.shifted.bias_torques(block, idx, self.results, self._bias_used)

    @property
    def awaiting(self) -> bool:
        """Solved with :attr:`mode`, waiting for :meth:`decide` (:attr:`awaits_mode`)."""
        return self.awaits_mode and self.results is not None

    def decide(self, mode: AccelBiasMode) -> None:
        """Solve again with ``mode`` when it is not :attr:`mode` (from the same accumulators:
        the limbs' b̂ disagreed, ``legid.bias_agreement``), then evaluate the held-out rows of the
        block the identification part ended in."""
        assert self.awaiting, "decide() follows the identification part"
        self.awaits_mode = False
        if mode != self.mode:
            self.mode = mode
            self.results = self._solve()
        pending, self._pending = self._pending, None
        if pending is not None and pending[3] > self.setup.n_identification:
            self._add_holdout(*pending)

    def _rows(self, block: Block, rows: slice | IntArray, variant: Variant) -> FloatArray:
        """(K, n, n_b) base-regressor rows of the block's local ``rows``."""
        motion = variant.shifted(self.dynamics.motion.motion(block.signals, rows))
        return self.dynamics.base_rows(block.signals, rows, motion)

    def _add_inverse_dynamics(self, block: Block, moving: BoolArray, g0: int, g1: int) -> None:
        nominal = self.variants[0]
        if "inverse_dynamics" not in nominal.accumulators:
            if self.cache is not None:
                for rows in chunks(g0 - block.offset, g1 - block.offset):
                    self.cache.put(block.global_slice(rows), self._rows(block, rows, nominal))
            return
        tau = block.signals.tau[:, self.dynamics.columns]
        for rows in chunks(g0 - block.offset, g1 - block.offset):
            joint_keep = moving[rows]  # (K, n) rows per joint
            keep = joint_keep.any(axis=1)  # samples with a row of some joint
            if not keep.any() and self.cache is None:
                continue
            idx = np.arange(rows.start, rows.stop)[keep]
            mask = joint_keep[keep]
            if self.cache is not None:
                W_all = self._rows(block, rows, nominal)
                self.cache.put(block.global_slice(rows), W_all)
                W_b = W_all[keep]
            else:
                W_b = self._rows(block, idx, nominal)
            if idx.size == 0:
                continue
            errors, error_samples = None, None
            if self.variance is not None:
                errors, error_samples = self._error_rows(block, idx, W_b)
            G = None
            W_nominal = W_b
            if self.wide is not None:
                G = self.shifted.force_rows(block, idx)
                W_nominal = self.wide.widen(W_b, G)
            nominal.accumulators["inverse_dynamics"].add(W_nominal, tau[idx], errors, mask=mask,
                                                         error_samples=error_samples)
            self.shifted.add_inverse_dynamics(block, idx, W_b, tau[idx], mask, G)

    def _error_rows(self, block: Block, idx: IntArray, W_kept: FloatArray
                    ) -> tuple[FloatArray, IntArray]:
        """Error rows (see ``legid.encoder_noise.error_rows``) of the kept samples ``idx`` of one
        chunk, and which of them (indices into ``idx``) they belong to, the others' being zero.

        Their Gram ``Σ_k E_k E_kᵀ`` is a sum of a smooth function of the trajectory, so it is
        evaluated on every :data:`ERROR_ROW_STRIDE`-th kept sample, scaled by √stride; only the
        q̈ error is propagated (:data:`ERROR_VELOCITY_TERMS`).
        """
        encoder = self.setup.encoder
        assert encoder is not None and self.variance is not None
        pick = np.arange(0, idx.size, ERROR_ROW_STRIDE)
        stride = idx.size / max(1, pick.size)
        sub = idx[pick]
        q, dq, ddq, _ = self.dynamics.joint_signals(block.signals, sub)
        motion = self.dynamics.motion.motion(block.signals, sub)
        rows = np.sqrt(stride) * error_rows(
            self.dynamics.regressor, self.dynamics.base, q, dq, ddq, motion, W_kept[pick],
            self.variance, encoder.gain[list(self.dynamics.columns)],
            velocity_terms=ERROR_VELOCITY_TERMS,
        )
        if self.wide is not None:  # zero on the wide G columns
            wide = np.zeros((*rows.shape[:2], self.wide.n_wide, rows.shape[3]))
            wide[:, :, : rows.shape[2]] = rows
            rows = wide
        return rows, pick

    def _acceleration_free_spans(self, block: Block, moving: BoolArray
                                 ) -> tuple[list[slice], BoolArray]:
        """The local spans to integrate with the acceleration-free form: the runs of
        identification samples where some joint is moving that start in the block's core, and
        the run carried from the block before; and the (L, n) samples per joint its rows
        follow (joint s's rows where its window's samples all have joint s moving)."""
        if "acceleration_free" not in self.variants[0].accumulators:
            return [], moving
        setup = self.setup
        local_ident_end = setup.n_identification - block.offset
        if not ACCELERATION_FREE_PER_JOINT:
            every = np.asarray(usable_samples(
                block.signals, self.dynamics.columns, limb=self.limb.name,
                options=setup.options, rate_hz=setup.rate_hz, level=self.every_level
            ).all(axis=1))
            moving = np.repeat(every[:, None], moving.shape[1], axis=1)
        mask = np.asarray(moving.any(axis=1))
        mask[max(0, local_ident_end):] = False
        window_s = setup.options.window_s or DEFAULT_WINDOW_S
        carried, self._carry = self._carry, None
        try:
            spans, self._carry = acceleration_free_segments(
                block, mask, carried, identification_end=local_ident_end,
                min_length=max(3, round(MIN_SEGMENT_S * setup.rate_hz)),
                window_starts=lambda t_s: window_boundaries(t_s, window_s),
            )
        except IdentificationError as err:
            raise IdentificationError(f"limb {self.limb.name}: {err}") from err
        return spans, moving

    def _add_holdout(self, block: Block, moving: BoolArray, g0: int, g1: int) -> None:
        """Sum the held-out squared torques and each method's squared prediction errors (their
        rows into :attr:`holdout` when deferred)."""
        assert self.results is not None or self.holdout is not None
        tau = block.signals.tau[:, self.dynamics.columns]
        nominal = self.variants[0]
        for rows in chunks(g0 - block.offset, g1 - block.offset):
            joint_keep = moving[rows]
            keep = joint_keep.any(axis=1)
            every = self.holdout is None  # every held-out sample too (not for pooled logs)
            W_all = None
            if self.cache is not None or every:
                W_all = self._rows(block, rows, nominal)
            if self.cache is not None:
                assert W_all is not None
                self.cache.put(block.global_slice(rows), W_all)
            bias = ({} if self.results is None else self.shifted.bias_torques(
                block, np.arange(rows.start, rows.stop), self.results, self._bias_used))
            if every and W_all is not None and self.results is not None:
                self._n_holdout_all += rows.stop - rows.start
                self._tau_sq_all += np.sum(tau[rows] ** 2, axis=0)
                for name, result in self.results.items():
                    error = tau[rows] - predict(W_all, result.fitted_parameters)
                    if name in bias:
                        error = error + bias[name]
                    self._error_sq_all[name] = (self._error_sq_all.get(name, 0.0)
                                                + np.sum(error**2, axis=0))
            if not keep.any():
                continue
            idx = np.arange(rows.start, rows.stop)[keep]
            mask = joint_keep[keep]
            W_b = W_all[keep] if W_all is not None else self._rows(block, idx, nominal)
            self._n_holdout += mask.sum(axis=0)
            self._tau_sq += np.sum(np.where(mask, tau[idx], 0.0) ** 2, axis=0)
            if self.holdout is not None:
                self.holdout.add(W_b, tau[idx], mask=mask)
                continue
            assert self.results is not None
            for name, result in self.results.items():
                predicted = predict(W_b, result.fitted_parameters)
                if name in bias:
                    predicted = predicted - bias[name][keep]
                error = np.where(mask, tau[idx] - predicted, 0.0)
                self._error_sq[name] = self._error_sq.get(name, 0.0) + np.sum(error**2, axis=0)

    # ------------------------------------------------------------------ solving
    def _solve(self) -> dict[MethodName, MethodResult]:
        if self.wide is not None:
            base = self.dynamics.base
            theta0 = base.values(limb_prior(self.setup, self.dynamics))
            results, self.accel_bias, self._bias_used = solve_wide(
                self.variants, self.setup.options.methods, base, self.wide,
                mode=self.mode, sigma=self.accel_sigma, theta0=theta0,
                prior=self.prior)
            return results
        return solve_variants(self.variants, self.setup.options.methods, self.dynamics.base,
                              errors_in_variables=self.variance is not None, prior=self.prior)

    def finish(self, results: dict[MethodName, MethodResult]) -> None:
        """Hand a deferred identifier the results (solved from the pooled accumulators) and
        evaluate them on its held-out rows."""
        self.results = results
        if self.holdout is None or self.holdout.n_samples == 0:
            return
        factors = self.holdout.triangular_factors()  # ||W x − τ||² = ||R [x; −1]||² per joint
        self._error_sq = {name: np.sum((factors @ np.append(r.fitted_parameters, -1.0)) ** 2,
                                       axis=1) for name, r in results.items()}

    def holdout_sums(self) -> tuple[IntArray, FloatArray, dict[str, FloatArray]]:
        """Held-out rows, Σ τ² and each method's Σ (τ − τ̂)² per joint (after :meth:`finish`
        when deferred)."""
        return self._n_holdout, self._tau_sq, self._error_sq

    def with_holdout_sums(self, n: IntArray, tau_sq: FloatArray,
                          error_sq: dict[str, FloatArray]) -> None:
        """Replace the held-out sums (several logs' together)."""
        self._n_holdout, self._tau_sq, self._error_sq = n, tau_sq, error_sq

    def result(self) -> LimbAnalysis:
        """The limb's analysis, once every block was fed."""
        setup = self.setup
        if self.results is None or self.awaiting:
            raise IdentificationError(
                f"limb {self.limb.name}: the identification part was not fed completely; feed "
                "every block of the log in order"
            )
        torque_rms, holdout = self._holdout_rms()
        torque_rms_all, holdout_all = None, {}
        if self._n_holdout_all:
            torque_rms_all = np.sqrt(self._tau_sq_all / self._n_holdout_all)
            holdout_all = {m: np.sqrt(e / self._n_holdout_all)
                           for m, e in self._error_sq_all.items()}
        outcomes = {m: MethodOutcome(self.results[m], holdout.get(m), holdout_all.get(m))
                    for m in METHOD_NAMES if m in self.results}
        true_values = None
        if setup.log.truth is not None:
            regressor = self.dynamics.regressor
            true_values = self.dynamics.base.values(regressor.true_parameters(setup.log.truth))
        return LimbAnalysis(
            self.dynamics, true_values, torque_rms, outcomes,
            moving_fraction=float(np.mean(self._moving)) / max(1, setup.n_samples),
            joint_moving_fraction=self._moving / max(1, setup.n_samples),
            warnings=tuple(self.warnings), torque_rms_all=torque_rms_all,
            torque_noise_floor=self.noise_floor(), accel_bias=dict(self.accel_bias),
            friction_offset=self.friction_offset,
        )

    def noise_floor(self) -> FloatArray | None:
        """(n,) expected RMS [N·m] of the torque-sensor noise after each joint's filter
        (``Setup.torque_noise``), or None when the log does not say."""
        if not self.setup.torque_noise:
            return None
        return np.array([self.setup.torque_noise[c] for c in self.dynamics.columns])

    def joint_filter(self, k: int) -> FilterSettings:
        """The filter of the limb's ``k``-th joint's q and τ."""
        c = self.dynamics.columns[k]
        return self.setup.joint_settings[c] if self.setup.joint_settings else self.setup.settings

    def _holdout_rms(self) -> tuple[FloatArray | None, dict[str, FloatArray]]:
        if self.setup.n_identification >= self.setup.n_samples:
            return None, {}
        if not self._n_holdout.all():
            still = [j for j, k in zip(self.limb.joints, self._n_holdout, strict=True) if k == 0]
            self.warnings.append(f"no held-out sample has {', '.join(still)} moving: no "
                                 "validation")
            return None, {}
        torque_rms = np.sqrt(self._tau_sq / self._n_holdout)
        errors = {m: np.sqrt(e / self._n_holdout) for m, e in self._error_sq.items()}
        floor = self.noise_floor()
        at_floor: dict[str, list[str]] = {}
        for name, error in errors.items():
            poor = []
            for k, (joint, e, r) in enumerate(zip(self.limb.joints, error, torque_rms,
                                                   strict=True)):
                if not (r > 0 and e > POOR_HOLDOUT_FRACTION * r):
                    continue
                if floor is not None and at_noise_floor(
                        float(e), float(r), float(floor[k]), int(self._n_holdout[k]),
                        self.joint_filter(k), self.setup.rate_hz, POOR_HOLDOUT_FRACTION):
                    at_floor.setdefault(joint, []).append(f"{name} {100 * e / r:.0f}%")
                else:
                    poor.append(f"{joint} {100 * e / r:.0f}%")
            if poor and self.setup.ablated is not None:
                self.warnings.append(
                    f"{name} predicts the held-out torques poorly ({', '.join(poor)} of their "
                    f"RMS): the model leaves out {self.setup.ablated} while the body rotates; "
                    "the ablation, not the recording, is the likely cause"
                )
            elif poor:
                self.warnings.append(
                    f"{name} predicts the held-out torques poorly ({', '.join(poor)} of their "
                    "RMS): the identification part does not excite what the held-out part "
                    "needs; record a longer or richer log"
                )
        if at_floor:
            assert floor is not None
            self.warnings.append(floor_warning(at_floor, self.limb.joints, torque_rms, floor))
        return torque_rms, errors


__all__ = ["LimbIdentifier", "Variant", "solve_variants"]
