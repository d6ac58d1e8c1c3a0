"""``analyze()``: the analysis stages top to bottom, with no I/O of its own beyond reading the log.

read → condition signals → model → per limb: regressors → base parameters → methods → held-out
torque prediction. Every figure it returns is computed here from the log; nothing is cached.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from legid import io
from legid.base_parameters import BaseParameters, compute_base_parameters
from legid.encoder_noise import (
    EncoderNoise,
    derivative_noise_gain,
    error_rows,
    quantization_step,
    velocity_source,
)
from legid.errors import IdentificationError, ModelError, RecordingError, UsageError
from legid.identification import LimbAccumulator, MethodResult, predict, solve_direct, solve_eb
from legid.model import Limb, RobotModel
from legid.recording import Recording
from legid.regressors import DEFAULT_WINDOW_S, BaseMotion, FrictionModel, LimbRegressor
from legid.sample_selection import DEFAULT_MIN_SPEED, inside_windows, moving_samples, segments
from legid.schema import (
    META_VELOCITY_CONVENTION,
    VELOCITY_BACKWARD_DIFFERENCE,
    VELOCITY_INSTANTANEOUS,
)
from legid.signals import ConditionedSignals, FilterSettings, condition

METHODS: tuple[str, ...] = ("direct", "eb", "eb_accfree", "direct_accfree")
FILTERS: tuple[str, ...] = ("savgol", "kalman")
VELOCITY_CONVENTIONS: tuple[str, ...] = (
    "auto", VELOCITY_INSTANTANEOUS, VELOCITY_BACKWARD_DIFFERENCE,
)
#: Standard gravity [m/s²], the specific force of a body at rest.
STANDARD_GRAVITY = 9.80665
#: Rows per regressor chunk: bounds memory on long logs ((chunk, n, p) floats per limb).
CHUNK_SAMPLES = 4096
#: Samples used to find the data's own base parameters (evenly spread over the identification part).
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
#: Key of the prediction made with the recording's true base parameters.
TRUTH = "truth"


@dataclass(frozen=True)
class AnalysisOptions:
    """What ``legid-analyze`` was asked to do.

    Attributes:
        limbs: limbs to analyze (None: all).
        methods: a subset of :data:`METHODS`; empty: no identification (read, condition and
            model only, e.g. to apply parameters identified on another log).
        filter: ``"savgol"`` or ``"kalman"``.
        holdout: fraction of the log, at its end, kept for validation (0 ≤ holdout < 1).
        urdf: path of a URDF that replaces the one in the log.
        topics: topic remapping, as ``key=topic`` pairs (see ``legid.io.TopicMap``).
        topics_file: a TOML file of topic remappings.
        friction: which friction terms to identify.
        rotation: decouple with the IMU's rotation (False: the §2 simplification ω = ω̇ = 0).
        use_imu: decouple with the IMU (False: the body is assumed fixed and upright).
        window_s: window of the acceleration-free form [s] (None: :data:`DEFAULT_WINDOW_S`).
        velocity: the log's velocity convention, ``"auto"`` (from its metadata, else
            instantaneous), ``"instantaneous"`` or ``"backward_difference"`` (see
            ``legid.signals.condition``).
        filter_settings: explicit filter settings for every stream (None: chosen by the
            bandwidth rule of ``legid.signals``).
        sample_windows: limb -> time intervals ``(start_s, stop_s)`` (seconds since the log's
            first joint stamp) that identification and validation may use, e.g. the swing
            phases of a walking log (``legid.contact_forces.swing_windows``); limbs not named
            use every moving sample.
        min_speed: samples where a joint of the limb is slower than this [rad/s] are left out
            (see ``legid.sample_selection``); 0 keeps every sample.
        keep_predictions: also return every method's (and the truth's) torque prediction on
            every sample (``LimbAnalysis.predictions``, (N, n) floats per method), for the
            ``.rrd`` and the report.
        encoder_resolution: position step of the joint encoders [rad], whose quantisation
            error (variance step²/12) the ``direct`` method corrects for (errors in variables,
            ``legid.encoder_noise``); None: found from the logged positions when they lie on a
            grid; 0: no correction.
        imu_bias_std: (gyro [rad/s], accelerometer [m/s²]) 1σ per axis of the IMU's constant
            residual biases (after calibration). A constant bias is the same in every batch of
            rows, so no residual-based error can see it; its effect on every method's estimates
            is propagated (first order) and added to the covariance. None: not added.
    """

    limbs: tuple[str, ...] | None = None
    methods: tuple[str, ...] = METHODS
    filter: str = "savgol"
    holdout: float = 0.25
    urdf: str | None = None
    topics: tuple[str, ...] = ()
    topics_file: str | None = None
    friction: FrictionModel = field(default_factory=FrictionModel)
    rotation: bool = True
    use_imu: bool = True
    window_s: float | None = None
    min_speed: float = DEFAULT_MIN_SPEED
    velocity: str = "auto"
    filter_settings: FilterSettings | None = None
    sample_windows: Mapping[str, tuple[tuple[float, float], ...]] | None = None
    keep_predictions: bool = False
    encoder_resolution: float | None = None
    imu_bias_std: tuple[float, float] | None = None

    def validate(self) -> None:
        """Raise :class:`UsageError` for options that cannot work."""
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown:
            raise UsageError(
                f"unknown method(s) {', '.join(unknown)}: expected a subset of "
                f"{', '.join(METHODS)}"
            )
        if self.filter not in FILTERS:
            raise UsageError(
                f"unknown filter {self.filter!r}: expected one of {', '.join(FILTERS)}"
            )
        if not 0.0 <= self.holdout < 0.9:
            raise UsageError(f"--holdout must be in [0, 0.9), got {self.holdout}")
        if self.velocity not in VELOCITY_CONVENTIONS:
            raise UsageError(
                f"unknown velocity convention {self.velocity!r}: expected one of "
                f"{', '.join(VELOCITY_CONVENTIONS)}"
            )
        if self.min_speed < 0:
            raise UsageError(f"--min-speed must be ≥ 0, got {self.min_speed}")
        if self.window_s is not None and self.window_s <= 0:
            raise UsageError(f"--window must be positive, got {self.window_s}")
        if self.encoder_resolution is not None and not self.encoder_resolution >= 0:
            raise UsageError(f"encoder resolution must be ≥ 0, got {self.encoder_resolution}")
        if self.imu_bias_std is not None and (
            len(self.imu_bias_std) != 2 or not all(s >= 0 for s in self.imu_bias_std)
        ):
            raise UsageError(
                f"imu_bias_std must be (gyro ≥ 0, accel ≥ 0), got {self.imu_bias_std}"
            )


@dataclass(frozen=True)
class MethodOutcome:
    """One method's result on one limb, with its held-out torque prediction error.

    Attributes:
        result: estimates, standard errors, condition numbers, residuals (identification part).
        holdout_rms: (n,) RMS of measured − predicted torque on the held-out part [N·m], or None
            when there is no held-out part.
    """

    result: MethodResult
    holdout_rms: np.ndarray | None


@dataclass(frozen=True)
class LimbAnalysis:
    """Everything found about one limb.

    Attributes:
        limb: the limb (name, joints, links).
        base: the base parameters found from the data's own regressor.
        true_values: (n_b,) true base parameters when the log carries the truth, else None.
        torque_rms: (n,) RMS of the measured torque on the held-out part [N·m] (scale of
            ``holdout_rms``), or None.
        methods: method name -> outcome.
        moving_fraction: share of the log's samples where every joint of the limb moves (the
            samples identification and validation use; see ``legid.sample_selection``).
        warnings: what the limb's analysis noticed.
        predictions: with ``keep_predictions``: method name (and :data:`TRUTH` when known) ->
            (N, n) torque [N·m] predicted by the inverse-dynamics form with
            ``MethodResult.fitted_parameters`` on every sample of the log; else None.
    """

    limb: Limb
    base: BaseParameters
    true_values: np.ndarray | None
    torque_rms: np.ndarray | None
    methods: Mapping[str, MethodOutcome]
    moving_fraction: float = 1.0
    warnings: tuple[str, ...] = ()
    predictions: Mapping[str, np.ndarray] | None = None


@dataclass(frozen=True)
class Conditioned:
    """What the analysis knows once the signals are conditioned, before any limb is identified
    (handed to ``analyze``'s ``on_conditioned``, e.g. to start writing diagnostics meanwhile).

    Attributes:
        source: the log's path.
        options: the options used.
        recording: the log as read.
        model: the robot model.
        signals: the conditioned signals of the whole log.
        n_identification: samples used for identification (the first ones).
        limbs: the limbs that will be analyzed, in order.
    """

    source: str
    options: AnalysisOptions
    recording: Recording
    model: RobotModel
    signals: ConditionedSignals
    n_identification: int
    limbs: tuple[Limb, ...]


@dataclass(frozen=True)
class Analysis:
    """The answer of :func:`analyze`.

    Attributes:
        source: the log's path.
        options: the options used.
        recording: the log as read.
        model: the robot model the analysis used.
        signals: the conditioned signals of the whole log.
        n_identification: samples used for identification (the first ones).
        limbs: limb name -> analysis.
        body_rotates: whether the body's rotation was significant (see :func:`_body_rotates`).
        encoder_step: joint -> the encoder step [rad] whose quantization ``direct`` corrected
            for (errors in variables, ``legid.encoder_noise``); empty when no correction.
        warnings: what the reader, the signal stage and the methods noticed.
    """

    source: str
    options: AnalysisOptions
    recording: Recording
    model: RobotModel
    signals: ConditionedSignals
    n_identification: int
    limbs: Mapping[str, LimbAnalysis]
    body_rotates: bool
    warnings: tuple[str, ...]
    encoder_step: Mapping[str, float] = field(default_factory=dict)


def analyze(
    path: str | os.PathLike[str],
    options: AnalysisOptions | None = None,
    *,
    on_conditioned: Callable[[Conditioned], None] | None = None,
    on_limb: Callable[[LimbAnalysis], None] | None = None,
) -> Analysis:
    """Identify the base parameters of every limb of the robot in the log at ``path``.

    Args:
        path: the log (MCAP, rosbag2 folder, ROS 1 bag).
        options: what to do (default: every limb, every method).
        on_conditioned: called once the signals are conditioned, before identification.
        on_limb: called with each limb's analysis as soon as it is done.
    Raises:
        RecordingError, ModelError, SignalError, IdentificationError, UsageError: with a one-line
            message saying what was expected, what was found and what to do.
    """
    options = options or AnalysisOptions()
    options.validate()
    topics = _topic_map(options)
    # The commanded torques only stand in for missing efforts: read them only then.
    recording = io.read_recording(path, topics=topics, commanded=False)
    if recording.joints.effort is None:
        recording = io.read_recording(path, topics=topics)
    model = _robot_model(recording, options)
    velocity_convention = _velocity_convention(recording, options)
    signals = condition(
        recording,
        method=options.filter,
        settings=options.filter_settings,
        velocity_convention=velocity_convention,
    )
    limbs = _selected_limbs(model, options)  # unknown --limb names fail before any work
    n = signals.t_s.shape[0]
    n_identification = n if options.holdout == 0 else round(n * (1.0 - options.holdout))
    if n_identification < 10 and options.methods:
        raise RecordingError(
            f"only {n_identification} samples remain for identification after trimming and the "
            f"hold-out: record a longer log or lower --holdout",
            path=str(path),
        )
    if on_conditioned is not None:
        on_conditioned(Conditioned(str(path), options, recording, model, signals,
                                   n_identification, limbs if options.methods else ()))
    warnings: list[str] = [*recording.warnings, *signals.warnings]
    body_rotates = _body_rotates(signals, options, n_identification)
    backward = velocity_convention == VELOCITY_BACKWARD_DIFFERENCE
    run = _Run(
        model, signals, recording, options, n_identification, body_rotates,
        backward_velocity=backward,
        encoder=_encoder_noise(recording, signals, options, backward),
    )
    encoder_step = {} if run.encoder is None else {
        joint: float(np.sqrt(12.0 * v))
        for joint, v in zip(signals.joint_names, run.encoder.variance, strict=True) if v > 0
    }
    results: dict[str, LimbAnalysis] = {}
    for limb in limbs if options.methods else ():
        analysis = _analyze_limb(run, limb)
        results[limb.name] = analysis
        if on_limb is not None:
            on_limb(analysis)
        warnings.extend(f"{limb.name}: {w}" for w in analysis.warnings)
        for name, outcome in analysis.methods.items():
            warnings.extend(f"{limb.name} {name}: {w}" for w in outcome.result.warnings)
    return Analysis(
        source=str(path),
        options=options,
        recording=recording,
        model=model,
        signals=signals,
        n_identification=n_identification,
        limbs=results,
        body_rotates=body_rotates,
        warnings=tuple(warnings),
        encoder_step=encoder_step,
    )


def _encoder_noise(
    recording: Recording, signals: ConditionedSignals, options: AnalysisOptions, backward: bool
) -> EncoderNoise | None:
    """The encoders' error model, or None when the positions are exact (or not corrected)."""
    if not options.methods or options.encoder_resolution == 0:
        return None
    joints = recording.joints
    position = np.asarray(joints.position, dtype=np.float64)
    if options.encoder_resolution is None:
        step = quantization_step(position)
    else:
        step = np.full(position.shape[1], options.encoder_resolution)
    if not np.any(step > 0):
        return None
    source = velocity_source(position, joints.velocity, signals.rate_hz, backward)
    gain = derivative_noise_gain(signals.settings, signals.rate_hz, source)
    by_name = dict(zip(joints.names, step**2 / 12.0, strict=True))
    return EncoderNoise(np.array([by_name[j] for j in signals.joint_names]), gain)


def _velocity_convention(recording: Recording, options: AnalysisOptions) -> str:
    if options.velocity != "auto":
        return options.velocity
    return recording.metadata.get(META_VELOCITY_CONVENTION, VELOCITY_INSTANTANEOUS)


def _topic_map(options: AnalysisOptions) -> io.TopicMap | None:
    if options.topics_file is None and not options.topics:
        return None
    if options.topics_file is None:
        return io.TopicMap.from_pairs(options.topics)
    from_file = io.TopicMap.from_file(options.topics_file)
    if not options.topics:
        return from_file
    # --topic pairs override the file, key by key.
    overrides, default = io.TopicMap.from_pairs(options.topics), io.TopicMap()
    changed = {
        f.name: getattr(overrides, f.name)
        for f in dataclasses.fields(io.TopicMap)
        if getattr(overrides, f.name) != getattr(default, f.name)
    }
    return dataclasses.replace(from_file, **changed)


def _robot_model(recording: Recording, options: AnalysisOptions) -> RobotModel:
    if options.urdf is not None:
        try:
            urdf = Path(options.urdf).read_text()
        except OSError as err:
            raise UsageError(f"cannot read --urdf {options.urdf}: {err.strerror}") from err
    elif recording.urdf is not None:
        urdf = recording.urdf
    else:
        raise ModelError(
            f"{recording.source} carries no robot description (no robot.urdf attachment, no "
            f"/robot_description message): pass --urdf PATH"
        )
    imu_link = recording.imu.frame_id if recording.imu is not None else None
    limb_table = recording.metadata.get("limbs")
    limbs = _parse_limbs(limb_table) if limb_table else None
    model = RobotModel.from_urdf(urdf, imu_link=imu_link or None, limbs=limbs)
    missing = [j for limb in model.limbs for j in limb.joints if j not in recording.joints.names]
    if missing:
        raise RecordingError(
            f"the log's joint states have no data for joint(s) {', '.join(missing)} of the URDF; "
            f"the log has {', '.join(recording.joints.names)}: pass the matching --urdf",
            path=recording.source,
        )
    return model


def _parse_limbs(text: str) -> dict[str, list[str]] | None:
    import json

    try:
        table = json.loads(text)
    except json.JSONDecodeError:
        return None
    if not isinstance(table, dict):
        return None
    return {str(k): [str(j) for j in v] for k, v in table.items()}


def _selected_limbs(model: RobotModel, options: AnalysisOptions) -> tuple[Limb, ...]:
    if options.limbs is None:
        return model.limbs
    known = {limb.name: limb for limb in model.limbs}
    unknown = [name for name in options.limbs if name not in known]
    if unknown:
        raise UsageError(
            f"unknown limb(s) {', '.join(unknown)}: the robot's limbs are {', '.join(known)}"
        )
    return tuple(known[name] for name in options.limbs)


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


def _chunks(start: int, stop: int, size: int = CHUNK_SAMPLES) -> Iterator[slice]:
    for begin in range(start, stop, size):
        yield slice(begin, min(begin + size, stop))


@dataclass(frozen=True)
class _Run:
    """What every limb's analysis shares."""

    model: RobotModel
    signals: ConditionedSignals
    recording: Recording
    options: AnalysisOptions
    n_identification: int
    body_rotates: bool
    backward_velocity: bool
    encoder: EncoderNoise | None = None

    @property
    def rate_hz(self) -> float:
        return 1.0 / float(np.median(np.diff(self.signals.t_s)))


@dataclass(frozen=True)
class _LimbData:
    """One limb's signals and regressor (the limb's columns of the conditioned signals)."""

    regressor: LimbRegressor
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    moving: np.ndarray  # (N,) bool: samples the identification and validation use

    def inverse_dynamics(self, run: _Run, rows: slice | np.ndarray) -> np.ndarray:
        """(len(rows), n, p) inverse-dynamics rows with the run's base motion."""
        motion = base_motion(run.signals, run.options, rows, run.model)
        return self.regressor.inverse_dynamics(self.q[rows], self.dq[rows], self.ddq[rows], motion)


class _RowStore:
    """Base-regressor rows (N, n, n_b) of the samples already evaluated, kept while one limb is
    analyzed so that its predictions on every sample reuse them."""

    def __init__(self, n_samples: int, n_joints: int, n_base: int) -> None:
        self.rows = np.empty((n_samples, n_joints, n_base))
        self.filled = np.zeros(n_samples, dtype=bool)

    @staticmethod
    def create(run: _Run, data: _LimbData, base: BaseParameters) -> _RowStore | None:
        """A store when predictions are wanted and fit :data:`PREDICTION_STORE_BYTES`."""
        n, n_joints = data.q.shape
        if not run.options.keep_predictions or n * n_joints * len(base.names) * 8 > (
            PREDICTION_STORE_BYTES
        ):
            return None
        return _RowStore(n, n_joints, len(base.names))

    def put(self, rows: slice | np.ndarray, W_b: np.ndarray) -> None:
        self.rows[rows] = W_b
        self.filled[rows] = True

    def get(self, rows: slice) -> np.ndarray | None:
        """The rows when every one of them is stored, else None."""
        return self.rows[rows] if self.filled[rows].all() else None


def _analyze_limb(run: _Run, limb: Limb) -> LimbAnalysis:
    options = run.options
    regressor = LimbRegressor(
        run.model, limb.name, friction=options.friction, rotation=options.rotation
    )
    signals = run.signals
    columns = [signals.joint_names.index(j) for j in limb.joints]
    q, dq, ddq, tau = (x[:, columns] for x in (signals.q, signals.dq, signals.ddq, signals.tau))
    margin = int(np.ceil(_filter_support_s(signals) * run.rate_hz))
    usable = moving_samples(dq, min_speed=options.min_speed, margin=margin)
    if options.sample_windows is not None and limb.name in options.sample_windows:
        usable &= inside_windows(signals.t_s, options.sample_windows[limb.name])
    data = _LimbData(regressor, q, dq, ddq, tau, usable)
    warnings: list[str] = []
    base = _base_structure(run, limb, data, warnings)
    true_values = None
    if run.recording.truth is not None:
        true_values = base.values(regressor.true_parameters(run.recording.truth))
    store = _RowStore.create(run, data, base)
    results = {
        **_inverse_dynamics_methods(run, data, base, store),
        **_acceleration_free_methods(run, data, base),
    }
    if options.imu_bias_std is not None and options.use_imu and signals.omega is not None:
        results = _with_imu_bias(run, data, base, results, options.imu_bias_std)
    torque_rms, holdout = _validate(run, data, base, results, warnings, store)
    outcomes = {m: MethodOutcome(results[m], holdout.get(m)) for m in METHODS if m in results}
    predictions = None
    if options.keep_predictions:
        parameters = {m: outcome.result.fitted_parameters for m, outcome in outcomes.items()}
        if true_values is not None:
            parameters[TRUTH] = true_values
        predictions = _predict_every_sample(run, data, base, parameters, store)
    return LimbAnalysis(
        limb, base, true_values, torque_rms, outcomes,
        moving_fraction=float(data.moving.mean()), warnings=tuple(warnings),
        predictions=predictions,
    )


def _base_structure(
    run: _Run, limb: Limb, data: _LimbData, warnings: list[str]
) -> BaseParameters:
    """The base parameters of the limb, from the identification samples' own regressor."""
    ident_rows = np.nonzero(data.moving[: run.n_identification])[0]
    if ident_rows.size < 10 * len(limb.joints):
        raise IdentificationError(
            f"limb {limb.name}: only {ident_rows.size} of {run.n_identification} samples have "
            f"every joint moving faster than {run.options.min_speed} rad/s: the log does not "
            f"excite the limb; record a richer motion or lower --min-speed"
        )
    kept = ident_rows.size / run.n_identification
    if kept < 0.3:
        warnings.append(
            f"only {100 * kept:.0f}% of the identification samples have every joint moving "
            f"(|q̇| ≥ {run.options.min_speed} rad/s)"
        )
    sample = ident_rows[:: max(1, ident_rows.size // BASE_PARAMETER_SAMPLES)]
    motion = base_motion(run.signals, run.options, sample, run.model)
    if not run.body_rotates:
        # Gyro noise and bias alone would make rotation-only parameters look identifiable, with
        # condition numbers of 1e5: find the structure without the (insignificant) rotation.
        zeros = np.zeros_like(motion.angular_velocity)
        motion = BaseMotion(zeros, zeros, motion.specific_force)
    W = data.regressor.inverse_dynamics(data.q[sample], data.dq[sample], data.ddq[sample], motion)
    return compute_base_parameters(
        W.reshape(-1, W.shape[-1]),
        data.regressor.parameter_names,
        data.regressor.link_of_parameter,
    )


def _solve(
    acc: LimbAccumulator, base: BaseParameters, wanted: set[str], direct: str, eb: str
) -> dict[str, MethodResult]:
    out: dict[str, MethodResult] = {}
    if direct in wanted:
        out[direct] = solve_direct(acc, base.names, method=direct)
    if eb in wanted:
        out[eb] = solve_eb(acc, base.names, base.link, method=eb)
    return out


def _inverse_dynamics_methods(
    run: _Run, data: _LimbData, base: BaseParameters, store: _RowStore | None
) -> dict[str, MethodResult]:
    """``direct`` and ``eb`` on the inverse-dynamics rows of the moving identification samples
    (every evaluated row also goes to ``store``)."""
    wanted = set(run.options.methods) & {"direct", "eb"}
    if not wanted:
        return {}
    acc = LimbAccumulator(data.q.shape[1], len(base.names))
    # Encoder errors in variables (see legid.encoder_noise): only ``direct`` corrects for them.
    encoder = run.encoder if "direct" in wanted else None
    if encoder is not None:
        columns = [run.signals.joint_names.index(j) for j in data.regressor.limb.joints]
        variance = encoder.variance[columns]
    for rows in _chunks(0, run.n_identification):
        keep = data.moving[rows]
        if keep.any() or store is not None:
            W_b = base.reduce(data.inverse_dynamics(run, rows))
            if store is not None:
                store.put(rows, W_b)
            if keep.any():
                errors = None
                if encoder is not None and np.any(variance > 0):
                    errors = _error_rows(run, data, base, rows, keep, W_b[keep], variance,
                                         encoder)
                acc.add(W_b[keep], data.tau[rows][keep], errors)
    # The factors are those of the plain rows: E-B uses them as before, only direct reads the
    # error Grams.
    return _solve(acc, base, wanted, "direct", "eb")


def _error_rows(
    run: _Run,
    data: _LimbData,
    base: BaseParameters,
    rows: slice,
    keep: np.ndarray,
    W_kept: np.ndarray,
    variance: np.ndarray,
    encoder: EncoderNoise,
) -> np.ndarray:
    """Error rows (see ``legid.encoder_noise.error_rows``) of the kept samples of ``rows``.

    Their Gram ``Σ_k E_k E_kᵀ`` is a sum of a smooth function of the trajectory, so it is
    evaluated on every :data:`ERROR_ROW_STRIDE`-th kept sample, scaled by √stride, the other
    rows left zero; only the q̈ error is propagated (:data:`ERROR_VELOCITY_TERMS`).
    """
    idx = np.arange(rows.start, rows.stop)[keep]
    pick = np.arange(0, idx.size, ERROR_ROW_STRIDE)
    stride = idx.size / max(1, pick.size)
    sub = idx[pick]
    motion = base_motion(run.signals, run.options, sub, run.model)
    out = np.zeros((*W_kept.shape, 2 * W_kept.shape[1]))
    out[pick] = np.sqrt(stride) * error_rows(
        data.regressor, base, data.q[sub], data.dq[sub], data.ddq[sub], motion, W_kept[pick],
        variance, encoder.gain, velocity_terms=ERROR_VELOCITY_TERMS,
    )
    return out


def _with_imu_bias(
    run: _Run,
    data: _LimbData,
    base: BaseParameters,
    results: Mapping[str, MethodResult],
    bias_std: tuple[float, float],
) -> dict[str, MethodResult]:
    """``results`` with the covariance of constant IMU biases added (first order).

    Δθ ≈ Σ_i J_i b_i for gyro and accelerometer biases b_i (1σ ``bias_std`` per axis, constant
    over the log, so the same in every batch): J_i σ_i is found by re-running the estimators
    with ω (resp. f) shifted by σ_i along axis i; Cov = Σ_i (J_i σ_i)(J_i σ_i)ᵀ.
    """
    signals = run.signals
    deltas: dict[str, list[np.ndarray]] = {m: [] for m in results}
    # The sensitivity of the corrected and of the plain direct estimate differ by
    # O(E[ΔWᵀΔW] / WᵀW) (< 2 % on a realistic log): the re-runs are plain, and so is their
    # reference.
    reference = dict(results)
    if run.encoder is not None:
        plain = dataclasses.replace(run, encoder=None)
        reference.update(_inverse_dynamics_methods(plain, data, base, None))
    assert signals.omega is not None and signals.specific_force is not None
    for gyro, sigma in ((True, bias_std[0]), (False, bias_std[1])):
        if sigma == 0:
            continue
        for axis in range(3):
            shift = np.zeros(3)
            shift[axis] = sigma
            moved_signals = (
                dataclasses.replace(signals, omega=signals.omega + shift) if gyro
                else dataclasses.replace(signals, specific_force=signals.specific_force + shift)
            )
            moved = dataclasses.replace(run, signals=moved_signals, encoder=None)
            again = {
                **_inverse_dynamics_methods(moved, data, base, None),
                **_acceleration_free_methods(moved, data, base),
            }
            for m in results:
                deltas[m].append(again[m].fitted_parameters - reference[m].fitted_parameters)
    out: dict[str, MethodResult] = {}
    for m, result in results.items():
        if not deltas[m]:
            out[m] = result
            continue
        d = np.array(deltas[m])
        covariance = result.covariance + d.T @ d
        out[m] = dataclasses.replace(
            result, covariance=covariance, std_errors=np.sqrt(np.diag(covariance))
        )
    return out


def _acceleration_free_methods(
    run: _Run, data: _LimbData, base: BaseParameters
) -> dict[str, MethodResult]:
    """``direct_accfree`` and ``eb_accfree`` on windows within runs of moving samples."""
    wanted = set(run.options.methods) & {"direct_accfree", "eb_accfree"}
    if not wanted:
        return {}
    acc = LimbAccumulator(data.q.shape[1], len(base.names))
    # Backward-difference velocities (PyBullet, many drives): the momentum form discretized as
    # the integrator does (exact); instantaneous ones: the momentum form of Eq. (16) with the
    # trapezoid rule. See docs/methods.md.
    rows_of = (
        data.regressor.iter_discrete_momentum if run.backward_velocity
        else data.regressor.iter_acceleration_free
    )
    t_s = run.signals.t_s
    min_length = max(3, round(MIN_SEGMENT_S * run.rate_hz))
    for seg in segments(data.moving[: run.n_identification], min_length=min_length):
        motion = base_motion(run.signals, run.options, seg, run.model)
        for _, K_rows, Y_rows in rows_of(
            t_s[seg], data.q[seg], data.dq[seg], data.tau[seg], motion,
            window_s=run.options.window_s or DEFAULT_WINDOW_S, chunk=CHUNK_SAMPLES,
        ):
            acc.add(base.reduce(K_rows), Y_rows)
    return _solve(acc, base, wanted, "direct_accfree", "eb_accfree")


def _validate(
    run: _Run,
    data: _LimbData,
    base: BaseParameters,
    results: Mapping[str, MethodResult],
    warnings: list[str],
    store: _RowStore | None = None,
) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
    """Torque RMS of the held-out moving samples and each method's RMS prediction error there.

    Every method predicts with the inverse-dynamics form, so all compare on the same torques.
    With a ``store``, the rows of every held-out sample are evaluated and stored.
    """
    n_total = data.q.shape[0]
    if run.n_identification >= n_total:
        return None, {}
    holdout = np.arange(run.n_identification, n_total)[data.moving[run.n_identification:]]
    if holdout.size == 0:
        warnings.append("no held-out sample has every joint moving: no validation")
        return None, {}
    torque_rms = np.sqrt(np.mean(data.tau[holdout] ** 2, axis=0))
    if store is not None:
        for rows in _chunks(run.n_identification, n_total):
            store.put(rows, base.reduce(data.inverse_dynamics(run, rows)))
        W_hold = store.rows[holdout]
    else:
        W_hold = np.concatenate([
            base.reduce(data.inverse_dynamics(run, holdout[i:i + CHUNK_SAMPLES]))
            for i in range(0, holdout.size, CHUNK_SAMPLES)
        ])
    errors = {}
    joints = data.regressor.limb.joints
    for name, result in results.items():
        error = data.tau[holdout] - predict(W_hold, result.fitted_parameters)
        errors[name] = np.sqrt(np.mean(error**2, axis=0))
        poor = [
            f"{joint} {100 * e / r:.0f}%"
            for joint, e, r in zip(joints, errors[name], torque_rms, strict=True)
            if r > 0 and e > POOR_HOLDOUT_FRACTION * r
        ]
        if poor:
            warnings.append(
                f"{name} predicts the held-out torques poorly ({', '.join(poor)} of their RMS): "
                "the identification part does not excite what the held-out part needs; record "
                "a longer or richer log"
            )
    return torque_rms, errors


def _predict_every_sample(
    run: _Run,
    data: _LimbData,
    base: BaseParameters,
    parameters: Mapping[str, np.ndarray],
    store: _RowStore | None,
) -> dict[str, np.ndarray]:
    """key -> (N, n) torque predicted with each (n_b,) parameter vector on every sample (stored
    rows where the analysis evaluated them, the regressor again elsewhere)."""
    n_total, n_joints = data.q.shape
    out = {key: np.empty((n_total, n_joints)) for key in parameters}
    for rows in _chunks(0, n_total):
        W_b = store.get(rows) if store is not None else None
        if W_b is None:
            W_b = base.reduce(data.inverse_dynamics(run, rows))
        for key, x in parameters.items():
            out[key][rows] = predict(W_b, x)
    return out


def _body_rotates(signals: ConditionedSignals, options: AnalysisOptions, n: int) -> bool:
    """Whether the body's rotation during identification is more than gyro noise and bias."""
    if not options.use_imu or not options.rotation or signals.omega is None:
        return False
    omega = signals.omega[:n]
    spread = float(np.sqrt(np.mean(np.sum((omega - omega.mean(axis=0)) ** 2, axis=1))))
    return spread > ROTATION_EXCITATION_RAD_S


def _filter_support_s(signals: ConditionedSignals) -> float:
    """Half the time support of the differentiation filter [s]: how far a jump spreads."""
    settings = signals.settings
    if settings.method == "savgol" and settings.window_s is not None:
        return 0.5 * settings.window_s
    if settings.bandwidth_hz:
        return 1.0 / settings.bandwidth_hz
    return 0.02


__all__ = [
    "FILTERS",
    "METHODS",
    "TRUTH",
    "Analysis",
    "AnalysisOptions",
    "Conditioned",
    "LimbAnalysis",
    "MethodOutcome",
    "analyze",
    "base_motion",
]
