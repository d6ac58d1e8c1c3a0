"""What an analysis is asked to do: :class:`AnalysisOptions` and the names of its choices.

This module stays light (no numpy, scipy or pinocchio): the command line imports it to build its
``--help`` before any heavy library loads.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, get_args

from legid.errors import OptionError
from legid.friction import FrictionModel
from legid.schema import VelocityConvention

if TYPE_CHECKING:
    from legid.signals.settings import FilterKind, FilterSettings

MethodName = Literal["direct", "eb", "eb_accfree", "direct_accfree", "consistent"]
#: Every identification method, in the order results are shown (``legid.methods``).
METHOD_NAMES: tuple[MethodName, ...] = get_args(MethodName)
#: The methods run when none are named: all but ``consistent`` (opt-in: its weight search and
#: jackknife cost a few seconds per limb, ``docs/methods.md``).
DEFAULT_METHODS: tuple[MethodName, ...] = ("direct", "eb", "eb_accfree", "direct_accfree")
#: The filters (``legid.signals``).
FILTER_NAMES: tuple[FilterKind, ...] = ("savgol", "kalman")
VelocityChoice = Literal["auto", "instantaneous", "backward_difference"]
VELOCITY_CHOICES: tuple[VelocityChoice, ...] = get_args(VelocityChoice)
StreamMode = Literal["auto", "on", "off"]
STREAM_MODES: tuple[StreamMode, ...] = get_args(StreamMode)
StillBodyMode = Literal["auto", "on", "off"]
STILL_BODY_MODES: tuple[StillBodyMode, ...] = get_args(StillBodyMode)
AccelBiasMode = Literal["auto", "on", "off"]
ACCEL_BIAS_MODES: tuple[AccelBiasMode, ...] = get_args(AccelBiasMode)

#: Rows per regressor chunk: bounds memory on long logs ((chunk, n, p) floats per limb).
CHUNK_SAMPLES = 4096
#: Samples per block of a streamed analysis (16 chunks: 65.5 s at 1 kHz).
DEFAULT_BLOCK_SAMPLES = 16 * CHUNK_SAMPLES
#: ``stream="auto"`` streams logs with more joint values (samples × joints) than this: about
#: 17 minutes of 16 joints at 1 kHz, where the whole-log analysis would peak near 3.5 GB.
STREAM_ABOVE_VALUES = 2**24
#: Default speed below which a joint counts as stopped [rad/s] (``legid.sample_selection``).
DEFAULT_MIN_SPEED = 0.02
#: Largest held-out fraction.
MAX_HOLDOUT = 0.9


@dataclass(frozen=True)
class AnalysisOptions:
    """What an analysis is asked to do.

    Attributes:
        limbs: limbs to analyze (None: all).
        methods: a subset of :data:`METHOD_NAMES` (default :data:`DEFAULT_METHODS`); empty: no
            identification (read, condition and model only, e.g. to apply parameters identified
            on another log).
        filter: the differentiation filter, ``"savgol"`` or ``"kalman"``.
        holdout: fraction of the log, at its end, kept for validation (0 ≤ holdout < 0.9).
        urdf: path of a URDF that replaces the one in the log.
        topics: topic remapping, as ``key=topic`` pairs (see ``legid.io.TopicMap``).
        topics_file: a TOML file of topic remappings.
        friction: which friction terms to identify (default ``fv, fc``, and ``fo`` on the limbs
            whose data show a torque offset: ``legid.friction_offset``).
        rotation: decouple with the IMU's rotation (False: the §2 simplification ω = ω̇ = 0).
        use_imu: decouple with the IMU (False: the body is assumed fixed and upright).
        window_s: window of the acceleration-free form [s] (None: the regressors' default).
        min_speed: samples where a joint of the limb is slower than this [rad/s] are left out
            (see ``legid.sample_selection``); 0 keeps every sample.
        velocity: the log's velocity convention, ``"auto"`` (from its metadata, else
            instantaneous), ``"instantaneous"`` or ``"backward_difference"`` (see
            ``legid.signals.condition``).
        filter_settings: explicit settings of the joint signals' filter (None: chosen by the
            bandwidth rule of ``legid.signals``).
        sample_windows: limb -> time intervals ``(start_s, stop_s)`` (seconds since the log's
            first joint stamp) that identification and validation may use, e.g. the swing
            phases of a walking log (``legid.contact_forces.swing_windows``); limbs not named
            use every moving sample.
        keep_predictions: also return every method's (and the truth's) torque prediction on
            every sample (``LimbAnalysis.predictions``, (N, n) floats per method).
        encoder_resolution: position step of the joint encoders [rad], whose quantisation
            error (variance step²/12) the ``direct`` method corrects for (errors in variables,
            ``legid.encoder_noise``); None: found from the logged positions when they lie on a
            grid; 0: no correction.
        imu_bias_std: (gyro [rad/s], accelerometer [m/s²]) 1σ per axis of the IMU's constant
            residual biases (after calibration); their effect on every estimate is propagated
            (first order) and added to the covariance. None: not added.
        stream: ``"auto"``, ``"on"`` or ``"off"``: analyze the log block by block in bounded
            memory (``legid.streaming``; an indexed MCAP file only). ``"auto"`` streams logs of
            more than :data:`STREAM_ABOVE_VALUES` joint values.
        block_samples: samples per block when streaming (a multiple of :data:`CHUNK_SAMPLES`).
        still_body: ``"on"``: the body is still (welded, on a bench): ω = ω̇ = 0 and the
            gravity direction taken once from the whole log's mean specific force, instead of
            the IMU's per-sample signals and their noise (needs an IMU); ``"off"``: the IMU per
            sample; ``"auto"``: on when the conditioned IMU shows no motion
            (``legid.still_body``).
        accel_bias: the accelerometer's constant bias (IMU axes): ``"on"`` estimated with each
            limb's parameters (three nuisance columns, ``legid.accel_bias``), its uncertainty
            then in the covariance; ``"off"``: not estimated, its σ (``imu_bias_std``)
            propagated by shifted re-runs; ``"auto"``: estimated along the directions the
            data determine to within half that σ, propagated along the others.
        filter_cutoff_hz: cutoff frequencies [Hz] that replace the bandwidth rule's choice:
            ``"joints"`` every joint's, a joint's name its limb's filter, ``"imu"`` the IMU's
            (``legid.signals.choice``); also read from the ``[filter]`` table of
            ``topics_file``; these win.
        prior_urdf: path of the URDF whose inertials and joint friction the ``consistent``
            method regularizes towards (None: the analyzed model's, i.e. ``urdf`` or the log's).
    """

    limbs: tuple[str, ...] | None = None
    methods: tuple[MethodName, ...] = DEFAULT_METHODS
    filter: FilterKind = "savgol"
    holdout: float = 0.25
    urdf: str | None = None
    topics: tuple[str, ...] = ()
    topics_file: str | None = None
    friction: FrictionModel = field(default_factory=FrictionModel.default)
    rotation: bool = True
    use_imu: bool = True
    window_s: float | None = None
    min_speed: float = DEFAULT_MIN_SPEED
    velocity: VelocityChoice = "auto"
    filter_settings: FilterSettings | None = None
    sample_windows: Mapping[str, tuple[tuple[float, float], ...]] | None = None
    keep_predictions: bool = False
    encoder_resolution: float | None = None
    imu_bias_std: tuple[float, float] | None = None
    stream: StreamMode = "auto"
    block_samples: int = DEFAULT_BLOCK_SAMPLES
    filter_cutoff_hz: Mapping[str, float] | None = None
    still_body: StillBodyMode = "auto"
    accel_bias: AccelBiasMode = "auto"
    prior_urdf: str | None = None

    def validate(self) -> None:
        """Raise :class:`OptionError` (naming the option) for options that cannot work."""
        unknown = [m for m in self.methods if m not in METHOD_NAMES]
        if unknown:
            raise OptionError(
                f"unknown method(s) {', '.join(unknown)}: expected a subset of "
                f"{', '.join(METHOD_NAMES)}", option="methods", value=self.methods,
            )
        if self.prior_urdf is not None and "consistent" not in self.methods:
            raise OptionError("`prior_urdf` is the prior of the consistent method: add "
                              "consistent to `methods`", option="prior_urdf",
                              value=self.prior_urdf)
        _choice("filter", self.filter, FILTER_NAMES)
        _choice("velocity", self.velocity, VELOCITY_CHOICES)
        _choice("stream", self.stream, STREAM_MODES)
        _choice("still_body", self.still_body, STILL_BODY_MODES)
        _choice("accel_bias", self.accel_bias, ACCEL_BIAS_MODES)
        if not 0.0 <= self.holdout < MAX_HOLDOUT:
            raise OptionError(f"`holdout` must be in [0, {MAX_HOLDOUT:g}), got {self.holdout}",
                              option="holdout", value=self.holdout)
        if not (self.min_speed >= 0 and math.isfinite(self.min_speed)):
            raise OptionError(f"`min_speed` must be a finite speed ≥ 0 [rad/s], got "
                              f"{self.min_speed}", option="min_speed", value=self.min_speed)
        if self.window_s is not None and not (self.window_s > 0 and math.isfinite(self.window_s)):
            raise OptionError(f"`window_s` must be a finite duration > 0 [s], got "
                              f"{self.window_s}", option="window_s", value=self.window_s)
        if self.encoder_resolution is not None and not (
            self.encoder_resolution >= 0 and math.isfinite(self.encoder_resolution)
        ):
            raise OptionError(
                f"`encoder_resolution` must be a finite step ≥ 0 [rad], got "
                f"{self.encoder_resolution}", option="encoder_resolution",
                value=self.encoder_resolution,
            )
        if self.block_samples < CHUNK_SAMPLES or self.block_samples % CHUNK_SAMPLES:
            raise OptionError(
                f"`block_samples` must be a positive multiple of {CHUNK_SAMPLES}, got "
                f"{self.block_samples}", option="block_samples", value=self.block_samples,
            )
        for key, hz in (self.filter_cutoff_hz or {}).items():
            if not (isinstance(hz, int | float) and hz > 0 and math.isfinite(hz)):
                raise OptionError(f"`filter_cutoff_hz` of {key!r} must be a finite frequency "
                                  f"> 0 [Hz], got {hz!r}", option="filter_cutoff_hz",
                                  value=dict(self.filter_cutoff_hz or {}))
        if self.imu_bias_std is not None and (
            len(self.imu_bias_std) != 2
            or not all(s >= 0 and math.isfinite(s) for s in self.imu_bias_std)
        ):
            raise OptionError(
                f"`imu_bias_std` must be two finite values (gyro ≥ 0 [rad/s], accel ≥ 0 "
                f"[m/s²]), got {self.imu_bias_std}", option="imu_bias_std",
                value=self.imu_bias_std,
            )


def _choice(option: str, value: object, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise OptionError(f"unknown `{option}` {value!r}: expected one of {', '.join(choices)}",
                          option=option, value=value)


def velocity_convention(choice: VelocityChoice, metadata: Mapping[str, str]
                        ) -> VelocityConvention:
    """The velocity convention to analyze with: the choice, or the log's metadata for
    ``"auto"`` (instantaneous when the log does not say).

    Raises:
        RecordingError: the log's metadata names an unknown convention.
    """
    from legid.errors import RecordingError
    from legid.schema import META_VELOCITY_CONVENTION, VELOCITY_CONVENTIONS

    if choice != "auto":
        return choice
    stated = metadata.get(META_VELOCITY_CONVENTION, "instantaneous")
    for known in VELOCITY_CONVENTIONS:
        if stated == known:
            return known
    raise RecordingError(
        f"the log's metadata gives the velocity convention {stated!r}, expected one of "
        f"{', '.join(VELOCITY_CONVENTIONS)}: set `velocity` explicitly"
    )


__all__ = [
    "ACCEL_BIAS_MODES",
    "CHUNK_SAMPLES",
    "DEFAULT_BLOCK_SAMPLES",
    "DEFAULT_METHODS",
    "DEFAULT_MIN_SPEED",
    "FILTER_NAMES",
    "METHOD_NAMES",
    "STILL_BODY_MODES",
    "STREAM_ABOVE_VALUES",
    "STREAM_MODES",
    "VELOCITY_CHOICES",
    "AccelBiasMode",
    "AnalysisOptions",
    "MethodName",
    "StillBodyMode",
    "StreamMode",
    "VelocityChoice",
    "velocity_convention",
]
