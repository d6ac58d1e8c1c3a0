"""``analyze()``: the analysis stages top to bottom, with no I/O of its own beyond reading the log.

read → condition signals → model → per limb: regressors → base parameters → methods → held-out
torque prediction (``legid.limb_identification``). Every figure it returns is computed here from
the log; nothing is cached. Long indexed MCAP logs go block by block instead
(``legid.streaming``, same rows, bounded memory).
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Callable

import numpy as np

from legid import io
from legid.analysis_types import (
    CHUNK_SAMPLES,
    FILTERS,
    METHODS,
    STREAM_ABOVE_VALUES,
    TRUTH,
    VELOCITY_CONVENTIONS,
    Analysis,
    AnalysisOptions,
    Conditioned,
    LimbAnalysis,
    MethodOutcome,
)
from legid.encoder_noise import (
    EncoderNoise,
    derivative_noise_gain,
    quantization_step,
    velocity_source,
)
from legid.errors import ModelError, RecordingError, UsageError
from legid.limb_identification import (
    ROTATION_EXCITATION_RAD_S,
    Block,
    LimbIdentifier,
    RunContext,
    StrideSample,
    base_motion,
    base_structure,
    check_excitation,
    moving_mask,
    rotation_spread,
    structure_values,
    with_predictions,
)
from legid.model import Limb, RobotModel
from legid.recording import Recording
from legid.regressors import LimbRegressor
from legid.schema import (
    META_VELOCITY_CONVENTION,
    VELOCITY_BACKWARD_DIFFERENCE,
    VELOCITY_INSTANTANEOUS,
)
from legid.signals import ConditionedSignals, condition
from legid.text_input import read_text_file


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
        on_conditioned: called once the signals are conditioned, before identification (not
            called when the log is streamed: there are no whole-log signals).
        on_limb: called with each limb's analysis as soon as it is done.
    Raises:
        RecordingError, ModelError, SignalError, IdentificationError, UsageError: with a one-line
            message saying what was expected, what was found and what to do.
    """
    options = options or AnalysisOptions()
    options.validate()
    if streams(path, options):
        from legid.streaming import analyze_streamed

        return analyze_streamed(path, options, on_limb=on_limb)
    topics = topic_map(options)
    # The commanded torques only stand in for missing efforts: read them only then.
    recording = io.read_recording(path, topics=topics, commanded=False)
    if recording.joints.effort is None:
        recording = io.read_recording(path, topics=topics)
    model = robot_model(recording, options)
    velocity_convention = velocity_convention_of(recording, options)
    signals = condition(
        recording,
        method=options.filter,
        settings=options.filter_settings,
        velocity_convention=velocity_convention,
    )
    limbs = selected_limbs(model, options)  # unknown --limb names fail before any work
    n = signals.t_s.shape[0]
    n_identification = identification_samples(n, options, str(path))
    if on_conditioned is not None:
        on_conditioned(Conditioned(str(path), options, recording, model, signals,
                                   n_identification, limbs if options.methods else ()))
    warnings: list[str] = [*recording.warnings, *model.warnings, *signals.warnings]
    block = Block.whole(signals)
    rotation = StrideSample()
    if signals.omega is not None:
        rotation.add(np.arange(n), {"omega": signals.omega})
    body_rotates = rotates(rotation, options, n_identification, signals.omega is not None)
    backward = velocity_convention == VELOCITY_BACKWARD_DIFFERENCE
    ctx = RunContext(
        model=model, options=options, n_samples=n, n_identification=n_identification,
        rate_hz=signals.rate_hz, body_rotates=body_rotates, backward_velocity=backward,
        joint_names=signals.joint_names, has_imu=signals.omega is not None,
        truth=recording.truth,
        encoder=encoder_noise(recording, signals, options, backward),
    )
    results: dict[str, LimbAnalysis] = {}
    for limb in limbs if options.methods else ():
        moving = moving_mask(block, limb, options, ctx.rate_hz)
        sample = StrideSample()
        sample.add(np.flatnonzero(moving), functools.partial(
            structure_values, block, limb, options, model))
        identifier = limb_identifier(
            ctx, limb, sample, int(moving[:n_identification].sum()),
            keep_predictions=options.keep_predictions,
        )
        identifier.feed(block)
        collect(with_predictions(identifier, block) if options.keep_predictions
                else identifier.result(), results, warnings, on_limb)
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
        encoder_step=encoder_steps(ctx.encoder, signals.joint_names),
        n_samples=n,
        duration_s=float(signals.t_s[-1] - signals.t_s[0]) if n > 1 else 0.0,
    )


def streams(path: str | os.PathLike[str], options: AnalysisOptions) -> bool:
    """Whether the log is analyzed block by block (see ``AnalysisOptions.stream``)."""
    if options.stream == "off":
        return False
    index = io.log_index(path)
    if options.stream == "on":
        if index is None:
            raise UsageError(
                f"--stream on needs an indexed MCAP file (one with a chunk index); {path} is "
                "not one: analyze it whole (--stream auto or off)"
            )
        if options.keep_predictions:
            raise UsageError(
                "every-sample predictions (the .rrd, the report's plots) need the whole log in "
                "memory: drop them or analyze with --stream off"
            )
        return True
    if index is None or options.keep_predictions:
        return False
    topics = topic_map(options) or io.TopicMap()
    messages = sum(index.message_counts.get(t, 0) for t in topics.joints)
    if messages <= STREAM_ABOVE_VALUES // 64:  # too short to need it with any number of joints
        return False
    first = io.read_recording(
        path, topics=topics, commanded=False,
        time_range=(index.start_ns, index.start_ns + 100_000_000),
    )
    return messages * len(first.joints.names) > STREAM_ABOVE_VALUES


def identification_samples(n: int, options: AnalysisOptions, path: str) -> int:
    """Samples of the identification part (the first ones) of an N-sample log."""
    n_identification = n if options.holdout == 0 else round(n * (1.0 - options.holdout))
    if n_identification < 10 and options.methods:
        raise RecordingError(
            f"only {n_identification} samples remain for identification after trimming and the "
            f"hold-out: record a longer log or lower --holdout",
            path=path,
        )
    return n_identification


def rotates(sample: StrideSample, options: AnalysisOptions, n_identification: int,
            has_imu: bool) -> bool:
    """Whether the body's rotation during identification is more than gyro noise and bias."""
    if not options.use_imu or not options.rotation or not has_imu:
        return False
    return rotation_spread(sample, n_identification) > ROTATION_EXCITATION_RAD_S


def limb_identifier(
    ctx: RunContext, limb: Limb, sample: StrideSample, n_moving_identification: int,
    *, keep_predictions: bool = False,
) -> LimbIdentifier:
    """The limb's identifier, its base parameters found on the structure ``sample``."""
    warnings: list[str] = []
    check_excitation(limb, n_moving_identification, ctx, warnings)
    options = ctx.options
    regressor = LimbRegressor(
        ctx.model, limb.name, friction=options.friction, rotation=options.rotation
    )
    _, values = sample.items(below=ctx.n_identification)
    base = base_structure(regressor, values, body_rotates=ctx.body_rotates)
    return LimbIdentifier(ctx, limb, base, regressor, warnings=warnings,
                          keep_predictions=keep_predictions)


def collect(
    analysis: LimbAnalysis,
    results: dict[str, LimbAnalysis],
    warnings: list[str],
    on_limb: Callable[[LimbAnalysis], None] | None,
) -> None:
    """File a finished limb: into ``results``, its warnings (prefixed with the limb and the
    method) into ``warnings``, then ``on_limb``."""
    name = analysis.limb.name
    results[name] = analysis
    warnings.extend(f"{name}: {w}" for w in analysis.warnings)
    for method, outcome in analysis.methods.items():
        warnings.extend(f"{name} {method}: {w}" for w in outcome.result.warnings)
    if on_limb is not None:
        on_limb(analysis)


def encoder_steps(encoder: EncoderNoise | None, joint_names: tuple[str, ...]) -> dict[str, float]:
    """joint -> encoder step [rad] corrected for (empty without correction)."""
    if encoder is None:
        return {}
    return {
        joint: float(np.sqrt(12.0 * v))
        for joint, v in zip(joint_names, encoder.variance, strict=True) if v > 0
    }


def encoder_noise(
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


def velocity_convention_of(recording: Recording, options: AnalysisOptions) -> str:
    if options.velocity != "auto":
        return options.velocity
    return recording.metadata.get(META_VELOCITY_CONVENTION, VELOCITY_INSTANTANEOUS)


def topic_map(options: AnalysisOptions) -> io.TopicMap | None:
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


def robot_model(recording: Recording, options: AnalysisOptions) -> RobotModel:
    if options.urdf is not None:
        urdf = read_text_file(options.urdf, option="urdf", what="a URDF robot description")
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


def selected_limbs(model: RobotModel, options: AnalysisOptions) -> tuple[Limb, ...]:
    if options.limbs is None:
        return model.limbs
    known = {limb.name: limb for limb in model.limbs}
    unknown = [name for name in options.limbs if name not in known]
    if unknown:
        raise UsageError(
            f"unknown limb(s) {', '.join(unknown)}: the robot's limbs are {', '.join(known)}"
        )
    return tuple(known[name] for name in options.limbs)


__all__ = [
    "CHUNK_SAMPLES",
    "FILTERS",
    "METHODS",
    "TRUTH",
    "VELOCITY_CONVENTIONS",
    "Analysis",
    "AnalysisOptions",
    "Conditioned",
    "LimbAnalysis",
    "MethodOutcome",
    "analyze",
    "base_motion",
]
