"""``analyze()``: the analysis stages top to bottom, the same for a whole log and a long one.

A log is a source of blocks of conditioned signals (``legid.blocks``): one block that spans it
(:class:`~legid.whole_log.WholeLogBlocks`), or, for long indexed MCAP logs, consecutive blocks
read by time range in bounded memory (:class:`~legid.streaming.StreamedBlocks`). Either goes
through the same stages: the robot model and the limbs (``legid.setup``), pass 1 over the blocks
(``legid.survey``: sample counts, the body-rotation test, each limb's base-parameter
structure), then pass 2, each block fed to every limb's ``LimbIdentifier`` (rows → methods →
held-out validation). Every figure it returns is computed from the log; nothing is cached.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from typing import Protocol

from legid.analysis import Analysis, Conditioned, LimbAnalysis, LogFacts, Setup
from legid.blocks import Block
from legid.limb_dynamics import LimbDynamics, MotionPolicy
from legid.limb_identification import LimbIdentifier, row_cache, with_predictions
from legid.options import AnalysisOptions
from legid.regressors import LimbRegressor
from legid.schema import VelocityConvention
from legid.setup import (
    check_excitation,
    encoder_noise,
    identification_samples,
    prior_parameters,
    prior_urdf_text,
    robot_model,
    rotates,
    selected_limbs,
)
from legid.streaming import StreamedBlocks, streams
from legid.survey import Survey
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

    def survey_blocks(self) -> Iterator[tuple[Block, tuple[str, ...]]]: ...

    def identify_blocks(self, survey: Survey) -> Iterator[Block]: ...


def analyze(
    path: str | os.PathLike[str],
    options: AnalysisOptions | None = None,
    *,
    on_conditioned: Callable[[Setup, Conditioned], None] | None = None,
    on_limb: Callable[[LimbAnalysis], None] | None = None,
) -> Analysis:
    """Identify the base parameters of every limb of the robot in the log at ``path``.

    Args:
        path: the log (MCAP, rosbag2 folder, ROS 1 bag).
        options: what to do (default: every limb, every method).
        on_conditioned: called once the setup is fixed, before identification, with the whole
            log's signals (not called when the log is streamed: there are none).
        on_limb: called with each limb's analysis as soon as it is done.
    Raises:
        RecordingError, ModelError, SignalError, IdentificationError, OptionError: with a
            one-line message saying what was expected, what was found and what to do.
    """
    options = options or AnalysisOptions()
    options.validate()
    prior_text = prior_urdf_text(options)  # a bad `prior_urdf` fails before the log is read
    source: BlockSource = (StreamedBlocks(path, options) if streams(path, options)
                           else WholeLogBlocks(path, options))
    first = source.first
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
    for block, reader_warnings in source.survey_blocks():
        survey.add(block, reader_warnings)
    n = survey.n_samples
    n_identification = identification_samples(n, options, str(path))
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
        body_rotates=rotates(survey.rotation, options, n_identification,
                             signals.omega is not None),
        encoder=encoder_noise(first.recording, signals, options,
                              backward=source.velocity_convention == "backward_difference"),
        block_samples=None if source.whole is not None else source.block_samples,
        prior=prior,
    )
    if on_conditioned is not None and source.whole is not None:
        on_conditioned(setup, source.whole)
    identifiers = [_identifier(setup, equations[limb.name], survey, keep_rows=(
        options.keep_predictions and source.whole is not None)) for limb in limbs]
    warnings = list(dict.fromkeys([*model.warnings, *survey.warnings]))
    results: dict[str, LimbAnalysis] = {}
    for block in source.identify_blocks(survey) if identifiers else ():
        for identifier in identifiers:
            identifier.feed(block)
            if block.last:  # a whole log: limb by limb, so that on_limb overlaps the next
                analysis = identifier.result()
                if options.keep_predictions and source.whole is not None:
                    analysis = with_predictions(analysis, block, identifier.cache)
                _collect(analysis, results, warnings, on_limb)
    return Analysis(setup, results, tuple(warnings), source.whole)


def _identifier(setup: Setup, equations: LimbDynamics, survey: Survey, *, keep_rows: bool
                ) -> LimbIdentifier:
    """The limb's identifier, its base parameters found on the survey's structure sample."""
    limb = equations.limb
    warnings = check_excitation(
        limb, survey.moving_identification(limb.name, setup.n_identification),
        setup.n_identification, setup.options)
    _, values = survey.structure[limb.name].items(below=setup.n_identification)
    assert values is not None  # check_excitation refused a limb without moving samples
    dynamics = equations.find_base(values, body_rotates=setup.body_rotates)
    return LimbIdentifier(setup, dynamics, warnings=tuple(warnings),
                          cache=row_cache(setup, dynamics) if keep_rows else None)


def _collect(analysis: LimbAnalysis, results: dict[str, LimbAnalysis], warnings: list[str],
             on_limb: Callable[[LimbAnalysis], None] | None) -> None:
    """File a finished limb: into ``results``, its warnings (prefixed with the limb and the
    method) into ``warnings``, then ``on_limb``."""
    name = analysis.limb.name
    results[name] = analysis
    warnings.extend(f"{name}: {w}" for w in analysis.warnings)
    for method, outcome in analysis.methods.items():
        warnings.extend(f"{name} {method}: {w}" for w in outcome.result.warnings)
    if on_limb is not None:
        on_limb(analysis)


__all__ = ["BlockSource", "analyze"]
