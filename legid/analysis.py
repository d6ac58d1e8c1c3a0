"""What an analysis answers: :class:`Analysis` and the types it is made of.

``Analysis.setup`` (:class:`Setup`) is what the analysis fixed before identifying any limb — the
same for a whole log and a streamed one. ``Analysis.inputs`` (:class:`Conditioned`) holds the
whole log's recording and conditioned signals, or None when the log was analyzed block by block:
the type says which, and consumers that need every sample ask for them with
:meth:`Analysis.whole`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from legid.accel_bias import BiasEstimate
from legid.base_parameters import BaseParameters
from legid.encoder_noise import EncoderNoise
from legid.errors import UsageError
from legid.identification import MethodResult
from legid.limb_dynamics import LimbDynamics, MotionPolicy
from legid.model import Limb, RobotModel
from legid.options import AnalysisOptions, MethodName
from legid.recording import Recording
from legid.schema import VELOCITY_BACKWARD_DIFFERENCE, VelocityConvention
from legid.signals import ConditionedSignals, FilterSettings

FloatArray = NDArray[np.float64]

#: Key of the prediction made with the recording's true base parameters.
TRUTH = "truth"


@dataclass(frozen=True)
class LogFacts:
    """What the analysis knows of the log as a whole (true of a streamed log too).

    Attributes:
        source: the log's path.
        joint_names: every joint the log measures (``/joint_states`` names).
        metadata: the log's ``legid`` metadata record (empty for logs of other tools).
        truth: the simulator's true parameters (name -> SI value), or None.
        has_imu: the log has IMU samples.
        contacts: the feet with true contact wrenches (``/contacts/<foot>``).
    """

    source: str
    joint_names: tuple[str, ...]
    metadata: Mapping[str, str]
    truth: Mapping[str, float] | None
    has_imu: bool
    contacts: tuple[str, ...]

    @classmethod
    def of(cls, recording: Recording, source: str) -> LogFacts:
        """The facts of a recording (its first block for a streamed log)."""
        return cls(source, tuple(recording.joints.names), dict(recording.metadata),
                   recording.truth, recording.imu is not None, tuple(recording.contacts))


@dataclass(frozen=True)
class Setup:
    """What one analysis fixes before identifying any limb.

    Attributes:
        log: facts of the log.
        options: the options used.
        model: the robot model.
        limbs: the limbs to analyze, in order.
        joint_names: the column order of the conditioned joint arrays.
        rate_hz: sample rate [Hz].
        settings: the filter of the torques (and of every joint's q without
            ``joint_settings``).
        imu_settings: the filter of the IMU signals, or None without IMU.
        imu_frame_id: the IMU's frame, or None without IMU.
        velocity_convention: how the log's velocities relate in time to positions.
        motion: how the body's motion enters the limb equations.
        n_samples: N, conditioned samples of the whole log.
        n_identification: samples used for identification (global indices below it).
        duration_s: time the conditioned samples span [s].
        body_rotates: whether rotation-only parameters are sought (the body's rotation is more
            than gyro noise and bias).
        encoder: the encoders' error model (``direct`` corrects for it), or None.
        block_samples: samples per block when the log is streamed, None for a whole log.
        joint_settings: each joint's q filter, in ``joint_names`` order (empty: ``settings``).
        prior: standard parameters (name -> value) the ``consistent`` method regularizes
            towards: the ``prior_urdf``'s, or the model's; None when ``consistent`` is not run.
        ablated: what of the body's measured motion an ablation leaves out of the model while
            the body moves (e.g. "the body's rotation (`rotation`)"), or None.
        torque_noise: (J,) expected RMS [N·m] of each joint's torque-sensor noise after its
            filter, in ``joint_names`` order (``legid.torque_noise``); empty: not known.
    """

    log: LogFacts
    options: AnalysisOptions
    model: RobotModel
    limbs: tuple[Limb, ...]
    joint_names: tuple[str, ...]
    rate_hz: float
    settings: FilterSettings
    imu_settings: FilterSettings | None
    imu_frame_id: str | None
    velocity_convention: VelocityConvention
    motion: MotionPolicy
    n_samples: int
    n_identification: int
    duration_s: float
    body_rotates: bool
    encoder: EncoderNoise | None
    block_samples: int | None
    joint_settings: tuple[FilterSettings, ...] = ()
    prior: Mapping[str, float] | None = None
    ablated: str | None = None
    torque_noise: tuple[float, ...] = ()

    @property
    def source(self) -> str:
        """The log's path."""
        return self.log.source

    @property
    def backward_velocity(self) -> bool:
        """The log's velocities are backward differences."""
        return self.velocity_convention == VELOCITY_BACKWARD_DIFFERENCE

    @property
    def encoder_step(self) -> dict[str, float]:
        """joint -> the encoder step [rad] ``direct`` corrects for (empty: no correction)."""
        if self.encoder is None:
            return {}
        return {joint: float(np.sqrt(12.0 * v))
                for joint, v in zip(self.joint_names, self.encoder.variance, strict=True)
                if v > 0}


@dataclass(frozen=True)
class Conditioned:
    """The whole log in memory: its recording and its conditioned signals.

    Attributes:
        recording: the log as read.
        signals: the conditioned signals of every sample.
    """

    recording: Recording
    signals: ConditionedSignals


@dataclass(frozen=True)
class MethodOutcome:
    """One method's result on one limb, with its held-out torque prediction error.

    Attributes:
        result: estimates, standard errors, condition numbers, residuals (identification part).
        holdout_rms: (n,) RMS of measured − predicted torque on the held-out part's moving
            samples [N·m], or None when there is no held-out part.
        holdout_rms_all: (n,) the same over every held-out sample [N·m] (the literature's
            validation RMS), or None.
    """

    result: MethodResult
    holdout_rms: FloatArray | None
    holdout_rms_all: FloatArray | None = None


@dataclass(frozen=True)
class LimbAnalysis:
    """Everything found about one limb.

    Attributes:
        dynamics: the limb's equations with its base parameters (found from the data's own
            regressor); ``dynamics.predict`` evaluates them on any signals.
        true_values: (n_b,) true base parameters when the log carries the truth, else None.
        torque_rms: (n,) RMS of the measured torque on the held-out part's moving samples
            [N·m] (scale of ``holdout_rms``), or None.
        methods: method name -> outcome.
        moving_fraction: share of the log's rows (samples × joints) identification and
            validation use: each joint's moving samples (``legid.sample_selection``).
        joint_moving_fraction: (n,) the same per joint (share of the log's samples), or None.
        warnings: what the limb's analysis noticed.
        predictions: with ``keep_predictions``: method name (and :data:`TRUTH` when known) ->
            (N, n) torque [N·m] predicted on every sample of the log; else None.
        torque_rms_all: (n,) RMS of the measured torque on every held-out sample [N·m] (scale of
            ``holdout_rms_all``), or None.
        friction_offset: the offset test that chose the friction model's ``fo`` (its
            ``OffsetTest.to_dict``), or None (a fixed model).
        torque_noise_floor: (n,) expected RMS [N·m] of the torque-sensor noise after each
            joint's filter: no parameters' held-out error goes below it on average
            (``legid.torque_noise``), or None when not known.
        accel_bias: per row form, what was done with the accelerometer's constant bias
            (``legid.accel_bias``: estimated, or its σ propagated); empty when not considered.
    """

    dynamics: LimbDynamics
    true_values: FloatArray | None
    torque_rms: FloatArray | None
    methods: Mapping[MethodName, MethodOutcome]
    moving_fraction: float = 1.0
    warnings: tuple[str, ...] = ()
    predictions: Mapping[str, FloatArray] | None = None
    torque_rms_all: FloatArray | None = None
    joint_moving_fraction: FloatArray | None = None
    torque_noise_floor: FloatArray | None = None
    accel_bias: Mapping[str, BiasEstimate] = field(default_factory=dict)
    friction_offset: Mapping[str, object] | None = None

    @property
    def limb(self) -> Limb:
        """The limb (name, joints, links)."""
        return self.dynamics.limb

    @property
    def base(self) -> BaseParameters:
        """The limb's base parameters."""
        return self.dynamics.base

    def prediction_parameters(self) -> dict[str, FloatArray]:
        """key -> (n_b,) the parameters every-sample predictions use: each method's fitted
        parameters, and the truth's when known."""
        out: dict[str, FloatArray] = {m: o.result.fitted_parameters
                                      for m, o in self.methods.items()}
        if self.true_values is not None:
            out[TRUTH] = self.true_values
        return out


@dataclass(frozen=True)
class Analysis:
    """The answer of :func:`legid.analyze`.

    Attributes:
        setup: what the analysis fixed before identification (log facts, model, filters,
            sample counts).
        limbs: limb name -> analysis.
        warnings: what the reader, the signal stage and the methods noticed.
        inputs: the whole log's recording and signals, or None when the log was analyzed block
            by block (``legid.streaming``).
    """

    setup: Setup
    limbs: Mapping[str, LimbAnalysis]
    warnings: tuple[str, ...]
    inputs: Conditioned | None

    @property
    def source(self) -> str:
        return self.setup.source

    @property
    def options(self) -> AnalysisOptions:
        return self.setup.options

    @property
    def model(self) -> RobotModel:
        return self.setup.model

    @property
    def n_samples(self) -> int:
        return self.setup.n_samples

    @property
    def n_identification(self) -> int:
        return self.setup.n_identification

    @property
    def duration_s(self) -> float:
        return self.setup.duration_s

    @property
    def streamed(self) -> bool:
        """The log was analyzed block by block: no whole-log signals."""
        return self.inputs is None

    def whole(self, what: str) -> Conditioned:
        """The whole log's recording and signals, for ``what`` (which needs every sample).

        Raises:
            UsageError: the log was analyzed block by block.
        """
        if self.inputs is None:
            raise UsageError(
                f"{what} needs every sample of the log, and {self.source} was analyzed block by "
                "block: analyze it whole (`stream='off'`)"
            )
        return self.inputs

    def __repr__(self) -> str:
        limbs = ", ".join(f"{n}: {len(a.base.names)} base parameters"
                          for n, a in self.limbs.items())
        kind = "streamed" if self.streamed else "whole"
        return (f"Analysis({self.source!r}, {self.n_samples} samples ({kind}), "
                f"limbs {{{limbs}}}, {len(self.warnings)} warnings)")


__all__ = [
    "TRUTH",
    "Analysis",
    "Conditioned",
    "LimbAnalysis",
    "LogFacts",
    "MethodOutcome",
    "Setup",
]
