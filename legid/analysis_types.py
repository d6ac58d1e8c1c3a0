"""What an analysis is asked (:class:`AnalysisOptions`) and what it answers (:class:`Analysis`).

Shared by the whole-log pipeline (``legid.pipeline``), the block-by-block one
(``legid.streaming``) and every consumer (report, summary, ``.rrd``, contact forces).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from legid.base_parameters import BaseParameters
from legid.errors import UsageError
from legid.identification import MethodResult
from legid.model import Limb, RobotModel
from legid.recording import Recording
from legid.regressors import FrictionModel
from legid.sample_selection import DEFAULT_MIN_SPEED
from legid.schema import VELOCITY_BACKWARD_DIFFERENCE, VELOCITY_INSTANTANEOUS
from legid.signals import ConditionedSignals, FilterSettings

METHODS: tuple[str, ...] = ("direct", "eb", "eb_accfree", "direct_accfree")
FILTERS: tuple[str, ...] = ("savgol", "kalman")
VELOCITY_CONVENTIONS: tuple[str, ...] = (
    "auto", VELOCITY_INSTANTANEOUS, VELOCITY_BACKWARD_DIFFERENCE,
)
STREAM_MODES: tuple[str, ...] = ("auto", "on", "off")
#: Rows per regressor chunk: bounds memory on long logs ((chunk, n, p) floats per limb).
CHUNK_SAMPLES = 4096
#: Samples per block of a streamed analysis (16 chunks: 65.5 s at 1 kHz).
DEFAULT_BLOCK_SAMPLES = 16 * CHUNK_SAMPLES
#: ``stream="auto"`` streams logs with more joint values (samples × joints) than this: about
#: 17 minutes of 16 joints at 1 kHz, where the whole-log analysis would peak near 3.5 GB.
STREAM_ABOVE_VALUES = 2**24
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
        stream: ``"auto"``, ``"on"`` or ``"off"``: analyze the log block by block in bounded
            memory (``legid.streaming``; an indexed MCAP file only). ``"auto"`` streams logs of
            more than :data:`STREAM_ABOVE_VALUES` joint values.
        block_samples: samples per block when streaming (a multiple of
            :data:`CHUNK_SAMPLES`).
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
    stream: str = "auto"
    block_samples: int = DEFAULT_BLOCK_SAMPLES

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
        if self.stream not in STREAM_MODES:
            raise UsageError(
                f"unknown stream mode {self.stream!r}: expected one of {', '.join(STREAM_MODES)}"
            )
        if self.block_samples < CHUNK_SAMPLES or self.block_samples % CHUNK_SAMPLES:
            raise UsageError(
                f"block_samples must be a positive multiple of {CHUNK_SAMPLES}, got "
                f"{self.block_samples}"
            )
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
        body_rotates: whether the body's rotation was significant (``legid.pipeline.rotates``).
        encoder_step: joint -> the encoder step [rad] whose quantization ``direct`` corrected
            for (errors in variables, ``legid.encoder_noise``); empty when no correction.
        warnings: what the reader, the signal stage and the methods noticed.
        n_samples: conditioned samples of the whole log (0: those of ``signals``).
        duration_s: time they span [s] (with ``n_samples`` 0: from ``signals``).
        streamed: True when the log was analyzed block by block (``legid.streaming``): then
            ``recording`` and ``signals`` hold the first block only (the survey window the
            filter settings were chosen on), and whole-log consumers (the ``.rrd``, contact
            forces, plots) refuse the analysis.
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
    n_samples: int = 0
    duration_s: float = 0.0
    streamed: bool = False

    def __post_init__(self) -> None:
        if not self.streamed and self.n_samples == 0:  # a whole-log analysis: from its signals
            t_s = self.signals.t_s
            object.__setattr__(self, "n_samples", int(t_s.shape[0]))
            object.__setattr__(self, "duration_s",
                               float(t_s[-1] - t_s[0]) if t_s.shape[0] > 1 else 0.0)


def require_whole_log(analysis: Analysis, what: str) -> None:
    """Refuse a streamed analysis where ``what`` needs every sample of the log.

    Raises:
        UsageError: ``analysis.streamed``.
    """
    if analysis.streamed:
        raise UsageError(
            f"{what} needs every sample of the log, and {analysis.source} was analyzed block by "
            "block (only its first block is in memory): analyze it with stream='off' "
            "(--stream off)"
        )
