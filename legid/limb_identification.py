"""One limb's identification, fed block by block: regressor rows → accumulators → solve → validate.

The whole-log analysis (``legid.pipeline``) feeds a single block that spans the log; the
streamed one (``legid.streaming``) feeds consecutive blocks of conditioned signals. Every
quantity is defined on the log's global sample index, so that both give the same rows in the
same order: inverse-dynamics rows in chunks aligned to multiples of :data:`CHUNK_SAMPLES`,
acceleration-free windows laid greedily from the start of each run of moving samples (a run
that outlives a block resumes in the next at its last whole window), held-out errors summed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.analysis_types import (
    CHUNK_SAMPLES,
    METHODS,
    TRUTH,
    AnalysisOptions,
    LimbAnalysis,
    MethodOutcome,
)
from legid.base_parameters import BaseParameters, compute_base_parameters
from legid.encoder_noise import EncoderNoise, error_rows
from legid.errors import IdentificationError
from legid.identification import LimbAccumulator, MethodResult, predict, solve_direct, solve_eb
from legid.model import Limb, RobotModel
from legid.regressors import DEFAULT_WINDOW_S, BaseMotion, LimbRegressor, window_boundaries
from legid.sample_selection import inside_windows, moving_samples, segments
from legid.signals import ConditionedSignals

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Standard gravity [m/s²], the specific force of a body at rest.
STANDARD_GRAVITY = 9.80665
#: Samples used to find the data's own base parameters: every j-th moving sample of the log, j
#: the smallest power of two that leaves at most twice this many (those of the identification
#: part are used). A power of two, so that a stream keeps the same samples as the whole log.
BASE_PARAMETER_SAMPLES = 4000
#: Spread (RMS about the mean) of the filtered gyro [rad/s] above which the body counts as
#: rotating, so that parameters excited only by body rotation are sought. Gyro noise of a MEMS IMU
#: after filtering is ~1e-3 rad/s and biases are constant; a shaken or walking body exceeds 0.1.
ROTATION_EXCITATION_RAD_S = 0.05
#: Held-out torque RMS error above this fraction of the joint's torque RMS gets a warning.
POOR_HOLDOUT_FRACTION = 0.1
#: Shortest run of moving samples the acceleration-free form integrates over [s].
MIN_SEGMENT_S = 0.05
#: Largest store (bytes, per limb) of the base-regressor rows that the identification and the
#: validation evaluate anyway, kept so that ``keep_predictions`` costs a matrix product instead of a
#: second regressor evaluation. Longer logs evaluate the regressor again, chunk by chunk.
PREDICTION_STORE_BYTES = 256 * 2**20
#: Every how many samples the encoder's error rows are evaluated: their Gram is a sum of a smooth
#: function of the trajectory. With :data:`ERROR_VELOCITY_TERMS` off, against every sample with
#: both terms, direct's estimates move by 0.008 standard error and its standard errors by 0.5 % on
#: a 10 s realistic hang log (``tests/test_encoder_noise.py``), for a sixteenth of the cost.
ERROR_ROW_STRIDE = 16
#: Whether the encoder's error in q̇ enters the error rows besides its error in q̈ (two more
#: regressor evaluations per joint). The q̇ error of a 19-bit encoder through the filter
#: (~2e-4 rad/s) moves torques ~100× less than its q̈ error (see :data:`ERROR_ROW_STRIDE`).
ERROR_VELOCITY_TERMS = False


@dataclass(frozen=True)
class RunContext:
    """What every limb and every block of one analysis share.

    Attributes:
        model: the robot model.
        options: the analysis options.
        n_samples: N, conditioned samples of the whole log.
        n_identification: samples used for identification (global indices below it).
        rate_hz: sample rate [Hz].
        body_rotates: whether rotation-only parameters are sought (see :func:`rotation_spread`).
        backward_velocity: the log's velocities are backward differences.
        joint_names: column order of the conditioned joint arrays.
        has_imu: the log has an IMU (its signals are conditioned).
        truth: the recording's true standard parameters, or None.
        encoder: the encoders' error model (``direct`` corrects for it), or None.
    """

    model: RobotModel
    options: AnalysisOptions
    n_samples: int
    n_identification: int
    rate_hz: float
    body_rotates: bool
    backward_velocity: bool
    joint_names: tuple[str, ...]
    has_imu: bool
    truth: Mapping[str, float] | None = None
    encoder: EncoderNoise | None = None


@dataclass(frozen=True)
class Block:
    """Conditioned signals of a span of the log.

    Attributes:
        signals: the span's signals (local arrays; ``t_s`` counts from the log's first stamp).
        offset: global index of local sample 0.
        core: local samples this block owns (consecutive blocks' cores tile the log).
        exact: local samples whose values equal those of the whole log's conditioning (⊇ core;
            beyond it the block's own edges have moved the filters).
        last: the block ends the log.
    """

    signals: ConditionedSignals
    offset: int
    core: slice
    exact: slice
    last: bool

    @staticmethod
    def whole(signals: ConditionedSignals) -> Block:
        """The whole log as one block."""
        n = signals.t_s.shape[0]
        return Block(signals, 0, slice(0, n), slice(0, n), True)


def base_motion(
    signals: ConditionedSignals,
    options: AnalysisOptions,
    rows: slice | np.ndarray,
    model: RobotModel,
) -> BaseMotion:
    """The body's motion at ``rows`` as the analysis uses it: from the IMU, or a fixed upright
    body (``use_imu=False`` or no IMU)."""
    n = signals.t_s[rows].shape[0]
    if not options.use_imu or signals.omega is None:
        # Body at rest and upright: the specific force is +g along the base's z, in IMU axes.
        up_in_imu = model.imu_rotation_in_base.T @ np.array([0.0, 0.0, STANDARD_GRAVITY])
        return BaseMotion.fixed(n, specific_force=up_in_imu)
    assert signals.omega_dot is not None and signals.specific_force is not None
    return BaseMotion(
        angular_velocity=signals.omega[rows],
        angular_acceleration=signals.omega_dot[rows],
        specific_force=signals.specific_force[rows],
    )


def filter_support_s(signals: ConditionedSignals) -> float:
    """Half the time support of the differentiation filter [s]: how far a jump spreads."""
    settings = signals.settings
    if settings.method == "savgol" and settings.window_s is not None:
        return 0.5 * settings.window_s
    if settings.bandwidth_hz:
        return 1.0 / settings.bandwidth_hz
    return 0.02


def moving_mask(
    block: Block, limb: Limb, options: AnalysisOptions, rate_hz: float
) -> NDArray[np.bool_]:
    """(L,) the block's samples that identification and validation may use for ``limb``."""
    signals = block.signals
    columns = [signals.joint_names.index(j) for j in limb.joints]
    margin = int(np.ceil(filter_support_s(signals) * rate_hz))
    usable = moving_samples(signals.dq[:, columns], min_speed=options.min_speed, margin=margin)
    if options.sample_windows is not None and limb.name in options.sample_windows:
        usable &= inside_windows(signals.t_s, options.sample_windows[limb.name])
    return usable


class StrideSample:
    """Every j-th of a stream of items, j the smallest power of two that keeps at most ``limit``
    of the items seen so far: the same items whether the stream comes whole or in pieces.

    Items are sample indices with values (arrays whose first axis is the item).
    """

    def __init__(self, limit: int = 2 * BASE_PARAMETER_SAMPLES) -> None:
        self.limit = limit
        self.stride = 1
        self._seen = 0
        self._index: list[IntArray] = []
        self._ranks: list[IntArray] = []
        self._values: list[dict[str, FloatArray]] = []

    def add(
        self,
        index: IntArray,
        values: Mapping[str, FloatArray] | Callable[[IntArray], Mapping[str, FloatArray]],
    ) -> None:
        """Offer the next items (in stream order): ``index`` (K,) and their ``values`` (name ->
        (K, ...)), or a function of the kept indices that returns the kept items' values (so
        that only those are computed)."""
        rank = self._seen + np.arange(index.shape[0])
        self._seen += index.shape[0]
        while (np.count_nonzero(rank % self.stride == 0)
               + sum(np.count_nonzero(r % self.stride == 0) for r in self._ranks)) > self.limit:
            self.stride *= 2
        for part, ranks in enumerate(self._ranks):
            thin = ranks % self.stride == 0
            self._index[part], self._ranks[part] = self._index[part][thin], ranks[thin]
            self._values[part] = {k: v[thin] for k, v in self._values[part].items()}
        keep = rank % self.stride == 0
        kept = values(index[keep]) if callable(values) else {
            k: np.asarray(v)[keep] for k, v in values.items()}
        self._index.append(index[keep])
        self._ranks.append(rank[keep])
        self._values.append({k: np.asarray(v) for k, v in kept.items()})

    def items(self, below: int | None = None) -> tuple[IntArray, dict[str, FloatArray]]:
        """The kept indices (those ``< below``) and their values."""
        if not self._index:
            return np.zeros(0, dtype=np.int64), {}
        index = np.concatenate(self._index)
        values = {k: np.concatenate([v[k] for v in self._values]) for k in self._values[0]}
        if below is not None:
            keep = index < below
            index, values = index[keep], {k: v[keep] for k, v in values.items()}
        return index, values


def rotation_spread(sample: StrideSample, n_identification: int) -> float:
    """RMS about the mean of the sampled gyro over the identification part [rad/s]."""
    _, values = sample.items(below=n_identification)
    omega = values.get("omega")
    if omega is None or omega.shape[0] == 0:
        return 0.0
    return float(np.sqrt(np.mean(np.sum((omega - omega.mean(axis=0)) ** 2, axis=1))))


def structure_values(block: Block, limb: Limb, options: AnalysisOptions, model: RobotModel,
                     rows: IntArray) -> dict[str, FloatArray]:
    """What :func:`base_structure` needs at the block's local ``rows``."""
    signals = block.signals
    columns = [signals.joint_names.index(j) for j in limb.joints]
    motion = base_motion(signals, options, rows, model)
    return {
        "q": signals.q[rows][:, columns],
        "dq": signals.dq[rows][:, columns],
        "ddq": signals.ddq[rows][:, columns],
        "omega": motion.angular_velocity,
        "omega_dot": motion.angular_acceleration,
        "force": motion.specific_force,
    }


def base_structure(
    regressor: LimbRegressor,
    values: Mapping[str, FloatArray],
    *,
    body_rotates: bool,
) -> BaseParameters:
    """The limb's base parameters from its regressor on the sampled moving samples."""
    motion = BaseMotion(values["omega"], values["omega_dot"], values["force"])
    if not body_rotates:
        # Gyro noise and bias alone would make rotation-only parameters look identifiable, with
        # condition numbers of 1e5: find the structure without the (insignificant) rotation.
        zeros = np.zeros_like(motion.angular_velocity)
        motion = BaseMotion(zeros, zeros, motion.specific_force)
    W = regressor.inverse_dynamics(values["q"], values["dq"], values["ddq"], motion)
    return compute_base_parameters(
        W.reshape(-1, W.shape[-1]), regressor.parameter_names, regressor.link_of_parameter
    )


def check_excitation(limb: Limb, n_moving: int, ctx: RunContext, warnings: list[str]) -> None:
    """Refuse a limb with too few moving identification samples; warn when they are few."""
    if n_moving < 10 * len(limb.joints):
        raise IdentificationError(
            f"limb {limb.name}: only {n_moving} of {ctx.n_identification} samples have "
            f"every joint moving faster than {ctx.options.min_speed} rad/s: the log does not "
            f"excite the limb; record a richer motion or lower --min-speed"
        )
    kept = n_moving / ctx.n_identification
    if kept < 0.3:
        warnings.append(
            f"only {100 * kept:.0f}% of the identification samples have every joint moving "
            f"(|q̇| ≥ {ctx.options.min_speed} rad/s)"
        )


def _shifted(motion: BaseMotion, shift: tuple[bool, int, float] | None) -> BaseMotion:
    """``motion`` with the gyro (True) or the accelerometer (False) offset by σ along an axis."""
    if shift is None:
        return motion
    gyro, axis, sigma = shift
    d = np.zeros(3)
    d[axis] = sigma
    if gyro:
        return BaseMotion(motion.angular_velocity + d, motion.angular_acceleration,
                          motion.specific_force)
    return BaseMotion(motion.angular_velocity, motion.angular_acceleration,
                      motion.specific_force + d)


@dataclass
class _Variant:
    """Accumulators of one version of the base motion: as measured, or shifted by one IMU bias
    (``legid.pipeline``'s ``imu_bias_std``)."""

    shift: tuple[bool, int, float] | None
    inverse: LimbAccumulator | None
    free: LimbAccumulator | None


class _RowStore:
    """Base-regressor rows (N, n, n_b) of the samples already evaluated, kept while one limb is
    analyzed so that its predictions on every sample reuse them (whole-log analyses only)."""

    def __init__(self, n_samples: int, n_joints: int, n_base: int) -> None:
        self.rows = np.empty((n_samples, n_joints, n_base))
        self.filled = np.zeros(n_samples, dtype=bool)

    def put(self, rows: slice, W_b: FloatArray) -> None:
        self.rows[rows] = W_b
        self.filled[rows] = True

    def get(self, rows: slice) -> FloatArray | None:
        """The rows when every one of them is stored, else None."""
        return self.rows[rows] if self.filled[rows].all() else None


class LimbIdentifier:
    """One limb's analysis, fed the blocks of the log in order (:meth:`feed`), then
    :meth:`result`.

    Args:
        ctx: what the analysis shares.
        limb: the limb.
        base: its base parameters (:func:`base_structure`).
        regressor: its regressor (with the analysis's friction and rotation options).
        warnings: what was noticed about the limb before (:func:`check_excitation`).
        keep_predictions: store rows for every-sample predictions (a whole-log block only).
    """

    def __init__(
        self,
        ctx: RunContext,
        limb: Limb,
        base: BaseParameters,
        regressor: LimbRegressor,
        *,
        warnings: list[str] | None = None,
        keep_predictions: bool = False,
    ) -> None:
        self.ctx, self.limb, self.base, self.regressor = ctx, limb, base, regressor
        self.columns = [ctx.joint_names.index(j) for j in limb.joints]
        self.warnings: list[str] = list(warnings or ())
        options = ctx.options
        wanted = set(options.methods)
        n, p = len(limb.joints), len(base.names)
        inverse, free = bool(wanted & {"direct", "eb"}), bool(wanted & {"direct_accfree",
                                                                         "eb_accfree"})
        shifts: list[tuple[bool, int, float] | None] = [None]
        if options.imu_bias_std is not None and options.use_imu and ctx.has_imu:
            shifts += [(gyro, axis, sigma) for gyro, sigma in
                       ((True, options.imu_bias_std[0]), (False, options.imu_bias_std[1]))
                       if sigma > 0 for axis in range(3)]
        self.variants = [
            _Variant(shift, LimbAccumulator(n, p) if inverse else None,
                     LimbAccumulator(n, p) if free else None)
            for shift in shifts
        ]
        encoder = ctx.encoder if "direct" in wanted else None
        self.variance = None if encoder is None else encoder.variance[self.columns]
        if self.variance is not None and not np.any(self.variance > 0):
            self.variance = None
        self.store: _RowStore | None = None
        if keep_predictions and ctx.n_samples * n * p * 8 <= PREDICTION_STORE_BYTES:
            self.store = _RowStore(ctx.n_samples, n, p)
        self.results: dict[str, MethodResult] | None = None
        self._carry: int | None = None  # global start of an open acceleration-free run's rest
        self._moving = 0
        self._tau_sq = np.zeros(n)
        self._error_sq: dict[str, FloatArray] = {}
        self._n_holdout = 0

    # ------------------------------------------------------------------ feeding
    def feed(self, block: Block) -> None:
        """Add the block's core (blocks in order, each core starting at a multiple of
        :data:`CHUNK_SAMPLES`)."""
        ctx = self.ctx
        g0, g1 = block.offset + block.core.start, block.offset + block.core.stop
        if g0 % CHUNK_SAMPLES:
            raise IdentificationError(
                f"block core starts at sample {g0}, expected a multiple of {CHUNK_SAMPLES}"
            )
        moving = moving_mask(block, self.limb, ctx.options, ctx.rate_hz)
        self._moving += int(moving[block.core].sum())
        ident_end = min(g1, ctx.n_identification)
        if g0 < ident_end:
            self._add_inverse_dynamics(block, moving, g0, ident_end)
            self._add_acceleration_free(block, moving)
        if g1 >= ctx.n_identification and self.results is None:
            self.results = self._solve()
        if g1 > ctx.n_identification:
            self._add_holdout(block, moving, max(g0, ctx.n_identification), g1)

    def _limb_signals(self, block: Block, rows: slice | IntArray) -> tuple[FloatArray, ...]:
        s = block.signals
        return tuple(x[rows][:, self.columns] for x in (s.q, s.dq, s.ddq, s.tau))

    def _rows(self, block: Block, rows: slice | IntArray, shift: tuple[bool, int, float] | None
              ) -> FloatArray:
        """(K, n, n_b) base-regressor rows of the block's local ``rows``."""
        q, dq, ddq, _ = self._limb_signals(block, rows)
        motion = _shifted(base_motion(block.signals, self.ctx.options, rows, self.ctx.model),
                          shift)
        return self.base.reduce(self.regressor.inverse_dynamics(q, dq, ddq, motion))

    def _add_inverse_dynamics(
        self, block: Block, moving: NDArray[np.bool_], g0: int, g1: int
    ) -> None:
        if self.variants[0].inverse is None:
            if self.store is not None:
                for rows in _chunks(g0 - block.offset, g1 - block.offset):
                    self.store.put(_global(rows, block), self._rows(block, rows, None))
            return
        tau = block.signals.tau[:, self.columns]
        for rows in _chunks(g0 - block.offset, g1 - block.offset):
            keep = moving[rows]
            if not keep.any() and self.store is None:
                continue
            idx = np.arange(rows.start, rows.stop)[keep]
            for variant in self.variants:
                assert variant.inverse is not None
                if variant.shift is None:
                    if self.store is not None:
                        W_all = self._rows(block, rows, None)
                        self.store.put(_global(rows, block), W_all)
                        W_b = W_all[keep]
                    else:
                        W_b = self._rows(block, idx, None)
                    if idx.size == 0:
                        continue
                    errors = None
                    if self.variance is not None:
                        errors = self._error_rows(block, idx, W_b)
                    variant.inverse.add(W_b, tau[idx], errors)
                elif idx.size:
                    variant.inverse.add(self._rows(block, idx, variant.shift), tau[idx])

    def _error_rows(self, block: Block, idx: IntArray, W_kept: FloatArray) -> FloatArray:
        """Error rows (see ``legid.encoder_noise.error_rows``) of the kept samples ``idx`` of one
        chunk.

        Their Gram ``Σ_k E_k E_kᵀ`` is a sum of a smooth function of the trajectory, so it is
        evaluated on every :data:`ERROR_ROW_STRIDE`-th kept sample, scaled by √stride, the other
        rows left zero; only the q̈ error is propagated (:data:`ERROR_VELOCITY_TERMS`).
        """
        encoder = self.ctx.encoder
        assert encoder is not None and self.variance is not None
        pick = np.arange(0, idx.size, ERROR_ROW_STRIDE)
        stride = idx.size / max(1, pick.size)
        sub = idx[pick]
        q, dq, ddq, _ = self._limb_signals(block, sub)
        motion = base_motion(block.signals, self.ctx.options, sub, self.ctx.model)
        out = np.zeros((*W_kept.shape, 2 * W_kept.shape[1]))
        out[pick] = np.sqrt(stride) * error_rows(
            self.regressor, self.base, q, dq, ddq, motion, W_kept[pick], self.variance,
            encoder.gain, velocity_terms=ERROR_VELOCITY_TERMS,
        )
        return out

    def _add_acceleration_free(self, block: Block, moving: NDArray[np.bool_]) -> None:
        """Acceleration-free rows of the runs of moving identification samples that start in
        the block's core, and of the run carried from the block before."""
        if self.variants[0].free is None:
            return
        ctx = self.ctx
        local_ident_end = ctx.n_identification - block.offset
        mask = moving.copy()
        mask[max(0, local_ident_end):] = False
        lo, hi = block.exact.start, block.exact.stop
        c0, c1 = block.core.start, block.core.stop
        min_length = max(3, round(MIN_SEGMENT_S * ctx.rate_hz))
        window_s = ctx.options.window_s or DEFAULT_WINDOW_S
        carried = None if self._carry is None else self._carry - block.offset
        self._carry = None
        consumed = carried is None
        for run in segments(mask[lo:hi], min_length=1):
            a, b = run.start + lo, run.stop + lo
            if carried is not None and a <= carried < b:
                start, consumed = carried, True
            elif c0 <= a < c1 and (a > lo or block.offset + a == 0):
                start = a
            else:
                continue  # a run of the block before, or of the next
            if b < hi or block.last or b >= local_ident_end:  # the run's end is in sight
                if start != a or b - a >= min_length:
                    self._integrate(block, slice(start, b))
                continue
            # The run goes on beyond what this block conditioned exactly: integrate its whole
            # windows up to the core's end; the next block resumes at the last boundary.
            real = window_boundaries(block.signals.t_s[start:b], window_s)[:-1]
            m = int(np.searchsorted(real, c1 - start, side="right")) - 1
            if m >= 1:
                self._integrate(block, slice(start, start + int(real[m]) + 1))
                start += int(real[m])
            self._carry = block.offset + start
        if not consumed:
            raise IdentificationError(
                f"limb {self.limb.name}: the run of moving samples carried from the block "
                f"before (sample {block.offset + (carried or 0)}) is not in this block's exact "
                "part; the blocks' margins are too short for the filters"
            )

    def _integrate(self, block: Block, seg: slice) -> None:
        ctx = self.ctx
        rows_of = (
            self.regressor.iter_discrete_momentum if ctx.backward_velocity
            else self.regressor.iter_acceleration_free
        )
        q, dq, _, tau = self._limb_signals(block, seg)
        t_s = block.signals.t_s[seg]
        motion = base_motion(block.signals, ctx.options, seg, ctx.model)
        for variant in self.variants:
            assert variant.free is not None
            for _, K_rows, Y_rows in rows_of(
                t_s, q, dq, tau, _shifted(motion, variant.shift),
                window_s=ctx.options.window_s or DEFAULT_WINDOW_S, chunk=CHUNK_SAMPLES,
            ):
                variant.free.add(self.base.reduce(K_rows), Y_rows)

    def _add_holdout(self, block: Block, moving: NDArray[np.bool_], g0: int, g1: int) -> None:
        """Sum the held-out squared torques and each method's squared prediction errors."""
        assert self.results is not None
        tau = block.signals.tau[:, self.columns]
        for rows in _chunks(g0 - block.offset, g1 - block.offset):
            keep = moving[rows]
            if self.store is not None:
                W_all = self._rows(block, rows, None)
                self.store.put(_global(rows, block), W_all)
            if not keep.any():
                continue
            idx = np.arange(rows.start, rows.stop)[keep]
            W_b = W_all[keep] if self.store is not None else self._rows(block, idx, None)
            self._n_holdout += idx.size
            self._tau_sq += np.sum(tau[idx] ** 2, axis=0)
            for name, result in self.results.items():
                error = tau[idx] - predict(W_b, result.fitted_parameters)
                self._error_sq[name] = self._error_sq.get(name, 0.0) + np.sum(error**2, axis=0)

    # ------------------------------------------------------------------ solving
    def _solve(self) -> dict[str, MethodResult]:
        wanted = set(self.ctx.options.methods)
        nominal = self.variants[0]
        results = _solve_variant(nominal, self.base, wanted)
        if len(self.variants) == 1:
            return results
        # IMU biases: Δθ ≈ Σ_i J_i b_i, J_i σ_i from the estimators re-run on the shifted rows;
        # Cov = Σ_i (J_i σ_i)(J_i σ_i)ᵀ. The sensitivity of the corrected and of the plain
        # direct estimate differ by O(E[ΔWᵀΔW] / WᵀW) (< 2 % on a realistic log): the shifted
        # runs are plain, and so is their reference.
        reference = dict(results)
        if "direct" in results and self.variance is not None:
            assert nominal.inverse is not None
            reference["direct"] = solve_direct(nominal.inverse, self.base.names,
                                               errors_in_variables=False)
        deltas: dict[str, list[FloatArray]] = {m: [] for m in results}
        for variant in self.variants[1:]:
            again = _solve_variant(variant, self.base, wanted)
            for m in results:
                deltas[m].append(again[m].fitted_parameters - reference[m].fitted_parameters)
        out: dict[str, MethodResult] = {}
        for m, result in results.items():
            d = np.array(deltas[m])
            covariance = result.covariance + d.T @ d
            out[m] = dataclasses.replace(
                result, covariance=covariance, std_errors=np.sqrt(np.diag(covariance))
            )
        return out

    def result(self) -> LimbAnalysis:
        """The limb's analysis, once every block was fed."""
        ctx = self.ctx
        if self.results is None:
            raise IdentificationError(
                f"limb {self.limb.name}: the identification part was not fed completely; feed "
                "every block of the log in order"
            )
        torque_rms, holdout = self._holdout_rms()
        outcomes = {m: MethodOutcome(self.results[m], holdout.get(m))
                    for m in METHODS if m in self.results}
        true_values = None
        if ctx.truth is not None:
            true_values = self.base.values(self.regressor.true_parameters(ctx.truth))
        return LimbAnalysis(
            self.limb, self.base, true_values, torque_rms, outcomes,
            moving_fraction=self._moving / max(1, ctx.n_samples), warnings=tuple(self.warnings),
        )

    def _holdout_rms(self) -> tuple[FloatArray | None, dict[str, FloatArray]]:
        if self.ctx.n_identification >= self.ctx.n_samples:
            return None, {}
        if self._n_holdout == 0:
            self.warnings.append("no held-out sample has every joint moving: no validation")
            return None, {}
        torque_rms = np.sqrt(self._tau_sq / self._n_holdout)
        errors = {m: np.sqrt(e / self._n_holdout) for m, e in self._error_sq.items()}
        for name, error in errors.items():
            poor = [
                f"{joint} {100 * e / r:.0f}%"
                for joint, e, r in zip(self.limb.joints, error, torque_rms, strict=True)
                if r > 0 and e > POOR_HOLDOUT_FRACTION * r
            ]
            if poor:
                self.warnings.append(
                    f"{name} predicts the held-out torques poorly ({', '.join(poor)} of their "
                    "RMS): the identification part does not excite what the held-out part "
                    "needs; record a longer or richer log"
                )
        return torque_rms, errors

    def predictions(self, block: Block, parameters: Mapping[str, FloatArray]
                    ) -> dict[str, FloatArray]:
        """key -> (N, n) torque predicted with each (n_b,) parameter vector on every sample of a
        whole-log ``block`` (stored rows where the analysis evaluated them)."""
        n_total = block.signals.t_s.shape[0]
        out = {key: np.empty((n_total, len(self.columns))) for key in parameters}
        for rows in _chunks(0, n_total):
            W_b = self.store.get(rows) if self.store is not None else None
            if W_b is None:
                W_b = self._rows(block, rows, None)
            for key, x in parameters.items():
                out[key][rows] = predict(W_b, x)
        return out


def with_predictions(identifier: LimbIdentifier, block: Block) -> LimbAnalysis:
    """The limb's analysis with every method's (and the truth's) prediction on every sample."""
    analysis = identifier.result()
    parameters = {m: o.result.fitted_parameters for m, o in analysis.methods.items()}
    if analysis.true_values is not None:
        parameters[TRUTH] = analysis.true_values
    return dataclasses.replace(analysis, predictions=identifier.predictions(block, parameters))


def _solve_variant(variant: _Variant, base: BaseParameters, wanted: set[str]
                   ) -> dict[str, MethodResult]:
    out: dict[str, MethodResult] = {}
    for acc, direct, eb in ((variant.inverse, "direct", "eb"),
                            (variant.free, "direct_accfree", "eb_accfree")):
        if acc is None:
            continue
        if direct in wanted:
            out[direct] = solve_direct(acc, base.names, method=direct)
        if eb in wanted:
            out[eb] = solve_eb(acc, base.names, base.link, method=eb)
    return out


def _chunks(start: int, stop: int, size: int = CHUNK_SAMPLES) -> Iterator[slice]:
    for begin in range(start, stop, size):
        yield slice(begin, min(begin + size, stop))


def _global(rows: slice, block: Block) -> slice:
    return slice(rows.start + block.offset, rows.stop + block.offset)
