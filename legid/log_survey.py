"""Pass 1 of one log: its model, limbs, conditioned blocks surveyed and its :class:`Setup`.

:func:`survey_log` is what every analysis does before any limb is identified, for one log
(``legid.pipeline``) or each of several (``legid.pooled``); :func:`identifiers` then makes each
limb's :class:`~legid.limb_identification.LimbIdentifier` from the survey's structure sample.
A :class:`SurveyedLog` pickles without its block source, so that a worker process can survey a
log and hand the result back (``legid.parallel``).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from legid.analysis import Conditioned, LogFacts, Setup
from legid.blocks import Block
from legid.friction import FrictionModel
from legid.friction_offset import (
    MIN_OFFSET_SAMPLES,
    OffsetTest,
    chosen_friction,
    offset_test,
)
from legid.limb_dynamics import LimbDynamics, MotionPolicy
from legid.limb_identification import LimbIdentifier
from legid.options import AnalysisOptions
from legid.predictions import row_cache
from legid.regressors import LimbRegressor
from legid.sample_selection import SelectionLevel
from legid.sampling import StructureValues
from legid.schema import VelocityConvention
from legid.setup import (
    ablated_motion,
    accel_bias_mode,
    check_excitation,
    encoder_noise,
    every_joint_levels,
    identification_samples,
    imu_bias_std,
    prior_parameters,
    prior_urdf_text,
    robot_model,
    rotates,
    selected_limbs,
    selection_levels,
)
from legid.still_body import BodyMotion, still_motion
from legid.streaming import StreamedBlocks, streams
from legid.survey import Survey
from legid.torque_noise import torque_noise_floor
from legid.whole_log import WholeLogBlocks


class BlockSource(Protocol):
    """Where the blocks of a log come from (:class:`WholeLogBlocks`, :class:`StreamedBlocks`).

    Attributes:
        first: the first block's recording and conditioned signals.
        whole: the whole log's (None when it is read block by block).
        block_samples: samples per block of pass 2 (None: one block).
        rate_hz: sample rate [Hz].
        velocity_convention: the convention the signals are conditioned with.
    """

    first: Conditioned
    whole: Conditioned | None
    block_samples: int | None
    rate_hz: float
    velocity_convention: VelocityConvention

    def survey_blocks(self, jobs: int = 1) -> Iterator[tuple[Block, tuple[str, ...]]]: ...

    def identify_blocks(self, survey: Survey) -> Iterator[Block]: ...


def open_source(path: str | os.PathLike[str], options: AnalysisOptions) -> BlockSource:
    """The log's blocks: streamed for a long indexed MCAP log (``stream``), else one block."""
    if streams(path, options):
        return StreamedBlocks(path, options)
    return WholeLogBlocks(path, options)


@dataclass
class SurveyedLog:
    """A log after pass 1.

    Attributes:
        setup: what the analysis fixed (filters, sample counts, the model).
        equations: limb name -> its equations (base parameters not found yet).
        survey: pass 1's counts, boundaries and samples.
        warnings: the model's and the survey's warnings.
        source: the log's blocks (None once pickled: pass 2 then reads the log again).
        levels: limb -> how strictly each joint's rows are chosen (one level per joint) and,
            when some are relaxed, the warning
            (``legid.sample_selection``; absent: the strictest, ``"margin"``).
        offsets: limb -> its friction-offset test, when the offset was chosen from the data
            (``legid.friction_offset``).
        every_levels: limb -> the level of its acceleration-free rows (samples where every
            joint's row is used; ``legid.setup.every_joint_levels``).
    """

    setup: Setup
    equations: dict[str, LimbDynamics]
    survey: Survey
    warnings: tuple[str, ...]
    source: BlockSource | None = field(default=None, repr=False)
    levels: dict[str, tuple[tuple[SelectionLevel, ...], str | None]] = field(
        default_factory=dict)
    every_levels: dict[str, SelectionLevel] = field(default_factory=dict)
    offsets: dict[str, OffsetTest] = field(default_factory=dict)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["source"] = None  # the conditioned signals stay where they were read
        return state

    def structure(self, limb: str) -> StructureValues | None:
        """The limb's sampled moving identification samples (None: there are none)."""
        _, values = self.survey.structure[limb].items(below=self.setup.n_identification)
        return values

    def blocks(self, path: str | None = None) -> Iterator[Block]:
        """Pass 2's blocks (the log is read again, from ``path`` if given, when the source is
        gone)."""
        source = self.source or open_source(path or self.setup.source, self.setup.options)
        return source.identify_blocks(self.survey)


def survey_log(path: str | os.PathLike[str], options: AnalysisOptions, *, jobs: int = 1
               ) -> SurveyedLog:
    """Read and condition the log, survey its blocks and fix its :class:`Setup` (a streamed
    log's blocks read and conditioned on up to ``jobs`` processes).

    Raises:
        RecordingError, ModelError, SignalError, IdentificationError, OptionError: one line.
    """
    prior_text = prior_urdf_text(options)  # a bad `prior_urdf` fails before the log is read
    source = open_source(path, options)
    first = source.first
    bias, bias_warnings = imu_bias_std(first.recording, options)
    options = accel_bias_mode(dataclasses.replace(options, imu_bias_std=bias))
    model = robot_model(first.recording, options)
    prior = prior_parameters(model, options, prior_text)
    limbs = selected_limbs(model, options) if options.methods else ()  # unknown names fail
    signals = first.signals
    motion = MotionPolicy.of(use_imu=options.use_imu, has_imu=signals.omega is not None,
                             imu_rotation_in_base=model.imu_rotation_in_base)
    equations = {
        limb.name: LimbDynamics(
            LimbRegressor(model, limb.name, friction=options.friction, rotation=options.rotation),
            motion, signals.joint_names)
        for limb in limbs
    }
    survey = Survey(equations, options, source.rate_hz, source.block_samples)
    for block, reader_warnings in source.survey_blocks(jobs):
        survey.add(block, reader_warnings)
    n = survey.n_samples
    n_identification = identification_samples(n, options, str(path))
    still_warnings: list[str] = []
    if options.use_imu and signals.specific_force is not None and options.still_body != "off":
        body = BodyMotion.of(survey, n_identification)
        if options.still_body == "on" or body.is_still():
            motion, still_warnings = still_motion(body, asked=options.still_body == "on")
            equations = {name: LimbDynamics(e.regressor, motion, signals.joint_names)
                         for name, e in equations.items()}
            survey.use_still_body(equations, motion)
    if source.whole is not None:
        t_s = source.whole.signals.t_s
        duration_s = float(t_s[-1] - t_s[0]) if n > 1 else 0.0
    else:
        duration_s = survey.duration_s()
    setup = Setup(
        log=LogFacts.of(first.recording, str(path)), options=options, model=model, limbs=limbs,
        joint_names=signals.joint_names, rate_hz=source.rate_hz, settings=signals.settings,
        imu_settings=signals.imu_settings, imu_frame_id=signals.imu_frame_id,
        velocity_convention=source.velocity_convention, motion=motion, n_samples=n,
        n_identification=n_identification, duration_s=duration_s,
        body_rotates=motion.from_imu and rotates(
            survey.rotation, options, n_identification, signals.omega is not None),
        encoder=encoder_noise(first.recording, signals, options,
                              backward=source.velocity_convention == "backward_difference"),
        block_samples=None if source.whole is not None else source.block_samples,
        prior=prior,
        ablated=ablated_motion(survey.rotation, options, n_identification,
                               signals.omega is not None),
        joint_settings=signals.joint_settings,
        torque_noise=torque_noise_floor(first.recording, signals),
    )
    levels = selection_levels(survey, setup)
    every_levels = every_joint_levels(survey, setup)
    warnings = tuple(dict.fromkeys([*model.warnings, *survey.warnings, *bias_warnings,
                                    *still_warnings]))
    if any(note is not None for _, note in levels.values()):
        # The structure sample of a relaxed limb follows its samples: survey them again.
        survey = Survey(equations, options, source.rate_hz, source.block_samples,
                        {name: level for name, (level, _) in levels.items()})
        for block, _ in source.survey_blocks(jobs):
            survey.add(block)
    offsets = offset_tests(survey, equations, setup)
    if any(test.included for test in offsets.values()):
        equations = {name: with_friction(e, chosen_friction(e.regressor.friction,
                                                            offsets.get(name)))
                     for name, e in equations.items()}
        survey.dynamics = equations
    return SurveyedLog(setup, equations, survey, warnings, source, levels, every_levels,
                       offsets)


def offset_tests(survey: Survey, equations: Mapping[str, LimbDynamics], setup: Setup
                 ) -> dict[str, OffsetTest]:
    """Limb -> its friction-offset test on its structure sample (``legid.friction_offset``),
    when the friction model leaves the offset to be chosen."""
    if not setup.options.friction.choose_offset:
        return {}
    out: dict[str, OffsetTest] = {}
    for name, e in equations.items():
        _, values = survey.structure[name].items(below=setup.n_identification)
        if values is not None and values.q.shape[0] >= MIN_OFFSET_SAMPLES:
            out[name] = offset_test(e.regressor, values, body_rotates=setup.body_rotates)
    return out


def with_friction(equations: LimbDynamics, friction: FrictionModel) -> LimbDynamics:
    """``equations`` with the friction model ``friction`` (no base parameters yet)."""
    r = equations.regressor
    if r.friction == friction:
        return equations
    regressor = LimbRegressor(r.model, r.limb.name, friction=friction, rotation=r.rotation)
    return LimbDynamics(regressor, equations.motion, equations.joint_names)


def excitation_warnings(log: SurveyedLog, limb: str) -> list[str]:
    """The limb's excitation warnings (refuses a limb without enough moving samples)."""
    equations = log.equations[limb]
    _, note = log.levels.get(limb, ("margin", None))
    return [*([] if note is None else [note]), *check_excitation(
        equations.limb, log.survey.moving_identification(limb, log.setup.n_identification),
        log.setup.n_identification, log.setup.options, relaxed=note is not None)]


def identifiers(log: SurveyedLog, *, keep_rows: bool) -> list[LimbIdentifier]:
    """Each limb's identifier, its base parameters found on the log's structure sample."""
    out = []
    for name, equations in log.equations.items():
        warnings = excitation_warnings(log, name)
        offset = log.offsets.get(name)
        if offset is not None and offset.included:
            warnings.insert(0, offset.describe(name))
        values = log.structure(name)
        assert values is not None  # check_excitation refused a limb without moving samples
        dynamics = equations.find_base(values, body_rotates=log.setup.body_rotates)
        out.append(LimbIdentifier(log.setup, dynamics, warnings=tuple(warnings),
                                  cache=row_cache(log.setup, dynamics) if keep_rows else None,
                                  level=log.levels.get(name, ("margin", None))[0],
                                  every_level=log.every_levels.get(name, "margin")))
        out[-1].friction_offset = None if offset is None else offset.to_dict()
    return out


__all__ = ["BlockSource", "SurveyedLog", "excitation_warnings", "identifiers", "open_source",
           "survey_log"]
