"""The steps that set an analysis up, shared by the whole-log and the streamed analysis.

Reading (topic remapping; the commanded torques only when the efforts are missing), the robot
model and the limbs to analyze, the identification part, the encoders' error model, the
body-rotation test and the excitation check.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from typing import TYPE_CHECKING, Any

import numpy as np

from legid import io
from legid.encoder_noise import (
    EncoderNoise,
    derivative_noise_gain,
    quantization_step,
    velocity_source,
)
from legid.errors import IdentificationError, ModelError, OptionError, RecordingError, SignalError
from legid.model import Limb, RobotModel
from legid.options import ACCEL_BIAS_MODES, AnalysisOptions
from legid.recording import Recording
from legid.sample_selection import (
    Counts,
    SelectionLevel,
    describe_relaxation,
    relaxed_level,
    relaxed_levels,
)
from legid.sampling import GyroValues, StrideSample, rotation_spread
from legid.schema import META_IMU_BIAS_STD
from legid.signals import ConditionedSignals, condition
from legid.text_input import read_text_file

if TYPE_CHECKING:
    from legid.analysis import Setup
    from legid.survey import Survey

#: Spread (RMS about the mean) of the filtered gyro [rad/s] above which the body counts as
#: rotating, so that parameters excited only by body rotation are sought. Gyro noise of a MEMS IMU
#: after filtering is ~1e-3 rad/s and biases are constant; a shaken or walking body exceeds 0.1.
ROTATION_EXCITATION_RAD_S = 0.05
#: Fewest moving identification samples per joint of a limb.
MIN_SAMPLES_PER_JOINT = 10
#: Below this share of moving identification samples a limb gets a warning.
LOW_MOVING_SHARE = 0.3


def topic_map(options: AnalysisOptions) -> io.TopicMap | None:
    """The topics to read: the options' remapping (``topics`` pairs override ``topics_file``,
    key by key), or None for the log contract's."""
    if options.topics_file is None and not options.topics:
        return None
    if options.topics_file is None:
        return io.TopicMap.from_pairs(options.topics)
    from_file = io.TopicMap.from_file(options.topics_file)
    if not options.topics:
        return from_file
    overrides, default = io.TopicMap.from_pairs(options.topics), io.TopicMap()
    changed = {
        f.name: getattr(overrides, f.name)
        for f in dataclasses.fields(io.TopicMap)
        if getattr(overrides, f.name) != getattr(default, f.name)
    }
    return dataclasses.replace(from_file, **changed)


def read_log(path: str | os.PathLike[str], topics: io.TopicMap | None,
             time_range: tuple[int, int] | None = None) -> Recording:
    """The log (or the messages logged in ``time_range`` [ns]); the commanded torques are read
    only when the joint states carry no effort (they only stand in for it)."""
    recording = io.read_recording(path, topics=topics, commanded=False, time_range=time_range)
    if recording.joints.effort is None:
        recording = io.read_recording(path, topics=topics, time_range=time_range)
    return recording


def condition_explained(recording: Recording, **kwargs: Any) -> ConditionedSignals:
    """``legid.signals.condition(recording, **kwargs)``; when it fails, its message says what
    the reader noticed too (a damaged chunk skipped is what makes a gap, say)."""
    try:
        return condition(recording, **kwargs)
    except SignalError as err:
        if not recording.warnings:
            raise
        raise SignalError(f"{err} (the reader: {'; '.join(recording.warnings)})") from err


def _settings_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The topics/settings TOML file at ``path``, parsed.

    Raises:
        OptionError: unreadable, or not valid TOML (option ``topics_file``).
    """
    import tomllib

    try:
        return tomllib.loads(read_text_file(path, option="topics_file",
                                            what="a TOML file of topic names"))
    except tomllib.TOMLDecodeError as err:
        raise OptionError(f"{path} is not valid TOML: {err}", option="topics_file",
                          value=str(path)) from err


def filter_cutoffs(options: AnalysisOptions) -> dict[str, float]:
    """The cutoffs [Hz] given by hand: the ``[filter]`` table's ``cutoff_hz`` of
    ``options.topics_file`` (a number: every joint; a table: key -> Hz), then
    ``options.filter_cutoff_hz``.

    Raises:
        OptionError: the table is not a number or a table of numbers > 0 (option
            ``topics_file``).
    """
    out: dict[str, float] = {}
    if options.topics_file is not None:
        path = options.topics_file
        table = _settings_toml(path).get("filter", {})
        value = table.get("cutoff_hz") if isinstance(table, dict) else None
        if isinstance(value, int | float) and not isinstance(value, bool):
            value = {"joints": value}
        if value is not None and not (isinstance(value, dict) and all(
                isinstance(v, int | float) and not isinstance(v, bool)
                and math.isfinite(v) and v > 0 for v in value.values())):
            raise OptionError(f"{path}: [filter] cutoff_hz must be a frequency > 0 [Hz] or a "
                              "table of them (joints, imu, a joint's name)",
                              option="topics_file", value=str(path))
        out.update({str(k): float(v) for k, v in (value or {}).items()})
    out.update(options.filter_cutoff_hz or {})
    return out


def accel_bias_mode(options: AnalysisOptions) -> AnalysisOptions:
    """``options`` with ``accel_bias`` from the ``[imu]`` table of ``options.topics_file``
    (``accel_bias = "auto" | "on" | "off"``) when the option is left at ``"auto"``.

    Raises:
        OptionError: the value is not one of those (option ``topics_file``).
    """
    if options.topics_file is None or options.accel_bias != "auto":
        return options
    path = options.topics_file
    table = _settings_toml(path).get("imu", {})
    value = table.get("accel_bias") if isinstance(table, dict) else None
    if value is None:
        return options
    if value not in ACCEL_BIAS_MODES:
        raise OptionError(f"{path}: [imu] accel_bias must be one of "
                          f"{', '.join(ACCEL_BIAS_MODES)}, got {value!r}",
                          option="topics_file", value=str(path))
    return dataclasses.replace(options, accel_bias=value)


def imu_bias_std(recording: Recording, options: AnalysisOptions
                 ) -> tuple[tuple[float, float] | None, list[str]]:
    """The IMU's residual bias σ (gyro [rad/s], accelerometer [m/s²]) the standard errors take:
    ``options.imu_bias_std``, else the log's metadata (``schema.META_IMU_BIAS_STD``, what the
    recorder's sensor profile drew); and the warnings (a log with an IMU that says nothing)."""
    if options.imu_bias_std is not None or not options.use_imu or recording.imu is None:
        return options.imu_bias_std, []
    text = recording.metadata.get(META_IMU_BIAS_STD)
    if text is not None:
        try:
            value = json.loads(text)
            gyro, accel = (float(v) for v in value)
            if gyro >= 0 and accel >= 0 and np.isfinite([gyro, accel]).all():
                return (gyro, accel), []
        except (ValueError, TypeError):
            pass
        return None, [f"the log's {META_IMU_BIAS_STD!r} metadata is {text!r}, not two finite "
                      "values ≥ 0 [rad/s, m/s²]; the standard errors leave out the IMU's bias: "
                      "give `imu_bias_std`"]
    return None, ["the log does not say how large its IMU's residual biases are: the standard "
                  "errors leave them out (they understate on real sensors); give "
                  "`imu_bias_std` (gyro [rad/s], accelerometer [m/s²], 1σ per axis)"]


def limb_joints(recording: Recording, options: AnalysisOptions) -> list[tuple[str, ...]] | None:
    """Each limb's joints by the robot model (the groups that share a filter,
    ``legid.signals.choice``), or None when the log cannot be modelled (the analysis then says
    why when it builds the model)."""
    try:
        model = robot_model(recording, options)
    except (ModelError, OptionError, RecordingError):
        return None
    return [tuple(limb.joints) for limb in model.limbs]


def robot_model(recording: Recording, options: AnalysisOptions) -> RobotModel:
    """The robot model from ``options.urdf`` or the log's own description.

    Raises:
        OptionError: ``urdf`` cannot be read.
        ModelError: the log has no description, or it cannot be modelled.
        RecordingError: the log lacks joints of the model.
    """
    if options.urdf is not None:  # refuses FIFOs (they block), binary and non-UTF-8 files
        urdf = read_text_file(options.urdf, option="urdf", what="a URDF (XML) robot description")
    elif recording.urdf is not None:
        urdf = recording.urdf
    else:
        raise ModelError(
            f"{recording.source} carries no robot description (no robot.urdf attachment, no "
            "/robot_description message): give the robot's URDF (`urdf`)"
        )
    imu_link = recording.imu.frame_id if recording.imu is not None else None
    model = RobotModel.from_urdf(urdf, imu_link=imu_link or None,
                                 limbs=_limb_table(recording.metadata.get("limbs")))
    missing = [j for limb in model.limbs for j in limb.joints if j not in recording.joints.names]
    if missing:
        raise RecordingError(
            f"the log's joint states have no data for joint(s) {', '.join(missing)} of the URDF; "
            f"the log has {', '.join(recording.joints.names)}: give the matching URDF (`urdf`)",
            path=recording.source,
        )
    return model


def prior_urdf_text(options: AnalysisOptions) -> str | None:
    """The text of ``options.prior_urdf`` (None when not given or ``consistent`` is not asked
    for); read before the log, so that a bad file fails at once.

    Raises:
        OptionError: ``prior_urdf`` is not a readable UTF-8 text file.
    """
    if options.prior_urdf is None or "consistent" not in options.methods:
        return None
    return read_text_file(options.prior_urdf, option="prior_urdf",
                          what="a URDF (XML) robot description for `prior_urdf`")


def prior_parameters(model: RobotModel, options: AnalysisOptions, text: str | None
                     ) -> dict[str, float] | None:
    """The standard parameters ``consistent`` regularizes towards (name -> value): those of
    the prior URDF ``text`` (:func:`prior_urdf_text`), else the model's own; None when
    ``consistent`` is not asked for.

    Raises:
        OptionError: the prior URDF cannot be modelled, or lacks a body or joint of the
            analyzed model.
    """
    if "consistent" not in options.methods:
        return None
    own = model.standard_parameters()
    if text is None:
        return own
    try:
        prior = RobotModel.from_urdf(text, limbs={limb.name: list(limb.joints)
                                                 for limb in model.limbs})
    except ModelError as err:
        raise OptionError(f"{options.prior_urdf}: cannot model the prior URDF ({err}); give "
                          "the analyzed robot's CAD URDF (`prior_urdf`)", option="prior_urdf",
                          value=options.prior_urdf) from err
    values = prior.standard_parameters()
    missing = [name for name in own if name not in values]
    if missing:
        raise OptionError(
            f"{options.prior_urdf}: the prior URDF lacks {len(missing)} of the analyzed robot's "
            f"standard parameters (first: {', '.join(missing[:3])}); give a URDF with the same "
            "links and joints (`prior_urdf`)", option="prior_urdf", value=options.prior_urdf)
    return {name: values[name] for name in own}


def _limb_table(text: str | None) -> dict[str, list[str]] | None:
    """The log's limb table (limb -> joints), or None when it has none or a malformed one."""
    if not text:
        return None
    try:
        table = json.loads(text)
    except json.JSONDecodeError:
        return None
    if not isinstance(table, dict) or not all(
        isinstance(v, list) and all(isinstance(j, str) for j in v) for v in table.values()
    ):
        return None
    return {str(k): [str(j) for j in v] for k, v in table.items()}


def selected_limbs(model: RobotModel, options: AnalysisOptions) -> tuple[Limb, ...]:
    """The limbs to analyze (``options.limbs``, else all), in the model's order.

    Raises:
        OptionError: an unknown limb name (option ``limbs``).
    """
    if options.limbs is None:
        return model.limbs
    known = {limb.name: limb for limb in model.limbs}
    unknown = [name for name in options.limbs if name not in known]
    if unknown:
        folded = {name.lower(): name for name in known}
        hints = [f"{u} (did you mean {folded[u.lower()]}?)" if u.lower() in folded else u
                 for u in unknown]
        raise OptionError(
            f"unknown limb(s) {', '.join(hints)}: the robot's limbs are {', '.join(known)}",
            option="limbs", value=options.limbs,
        )
    return tuple(known[name] for name in options.limbs)


def identification_samples(n: int, options: AnalysisOptions, path: str) -> int:
    """Samples of the identification part (the first ones) of an N-sample log.

    Raises:
        RecordingError: fewer than 10 remain (with methods to run).
    """
    n_identification = n if options.holdout == 0 else round(n * (1.0 - options.holdout))
    if n_identification < 10 and options.methods:
        raise RecordingError(
            f"only {n_identification} samples remain for identification after trimming and the "
            "hold-out: record a longer log or lower the held-out fraction (`holdout`)",
            path=path,
        )
    return n_identification


def encoder_noise(recording: Recording, signals: ConditionedSignals, options: AnalysisOptions,
                  *, backward: bool) -> EncoderNoise | None:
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
    gains = {f: derivative_noise_gain(f, signals.rate_hz, source)
             for f in {signals.joint_filter(c) for c in range(len(signals.joint_names))}}
    gain = np.stack([gains[signals.joint_filter(c)] for c in range(len(signals.joint_names))])
    by_name = dict(zip(joints.names, step**2 / 12.0, strict=True))
    return EncoderNoise(np.array([by_name[j] for j in signals.joint_names]), gain)


def rotates(sample: StrideSample[GyroValues], options: AnalysisOptions, n_identification: int,
            has_imu: bool) -> bool:
    """Whether the body's rotation during identification is more than gyro noise and bias."""
    if not options.use_imu or not options.rotation or not has_imu:
        return False
    return rotation_spread(sample, n_identification) > ROTATION_EXCITATION_RAD_S


def selection_levels(survey: Survey, setup: Setup
                     ) -> dict[str, tuple[tuple[SelectionLevel, ...], str | None]]:
    """Limb -> how strictly each joint's rows are chosen
    (``legid.sample_selection.relaxed_levels``) and, when some joint's are relaxed, the warning
    that says so."""
    out: dict[str, tuple[tuple[SelectionLevel, ...], str | None]] = {}
    windows = setup.options.sample_windows or {}
    for limb in setup.limbs:
        filters = [setup.joint_settings[setup.joint_names.index(j)] for j in limb.joints
                   if setup.joint_settings and j in setup.joint_names] or [setup.settings]
        margin_s = max(f.support_s() for f in filters)  # the limb's filter's half-support
        kept = survey.kept(limb.name, setup.n_identification)
        # Samples chosen by time windows (the swing phases, the user's) are not relaxed: a
        # window's edges are where the excluded motion (the stance's contact) begins.
        strict: tuple[SelectionLevel, ...] = tuple("margin" for _ in limb.joints)
        levels = (strict if limb.name in windows
                  else relaxed_levels(dict(kept), setup.n_identification))
        note = None if set(levels) == {"margin"} else describe_relaxation(
            dict(kept), setup.n_identification, levels, limb.joints,
            min_speed=setup.options.min_speed, margin_s=margin_s)
        out[limb.name] = (levels, note)
    return out


def every_joint_levels(survey: Survey, setup: Setup) -> dict[str, SelectionLevel]:
    """Limb -> the level of the samples where every joint's row is used (the
    acceleration-free rows): the strictest that keeps :data:`RELAX_BELOW` of the identification
    samples (``legid.sample_selection.relaxed_level``; ``"margin"`` with time windows)."""
    windows = setup.options.sample_windows or {}
    return {limb.name: "margin" if limb.name in windows else relaxed_level(
        survey.kept_every(limb.name, setup.n_identification), setup.n_identification)
        for limb in setup.limbs}


def ablated_motion(sample: StrideSample[GyroValues], options: AnalysisOptions,
                   n_identification: int, has_imu: bool) -> str | None:
    """What of the body's measured rotation an ablation (`use_imu=False`, `rotation=False`)
    leaves out of the model, or None (no ablation, no IMU, or a body that does not rotate)."""
    if not has_imu or (options.use_imu and options.rotation):
        return None
    if rotation_spread(sample, n_identification) <= ROTATION_EXCITATION_RAD_S:
        return None
    return ("the IMU (`use_imu`)" if not options.use_imu
            else "the body's rotation (`rotation`)")


def check_excitation(limb: Limb, n_moving: Counts, n_identification: int,
                     options: AnalysisOptions, *, relaxed: bool = False) -> list[str]:
    """Refuse a limb with a joint of too few moving identification samples (``n_moving`` (n,)
    per joint); warn when they are few (not when the selection was relaxed: that has its own
    warning).

    Returns:
        The warnings.
    Raises:
        IdentificationError: a joint moves in fewer than 10 × n identification samples.
    """
    counts = dict(zip(limb.joints, (int(c) for c in n_moving), strict=True))
    least = min(counts, key=counts.__getitem__)
    if counts[least] < MIN_SAMPLES_PER_JOINT * len(limb.joints):
        raise IdentificationError(
            f"limb {limb.name}: only {counts[least]} of {n_identification} samples have "
            f"joint {least} moving faster than {options.min_speed} rad/s: the log does not "
            "excite the limb; record a richer motion or lower the minimum speed (`min_speed`)"
        )
    low = [f"{j} {100 * c / n_identification:.0f}%" for j, c in counts.items()
           if c < LOW_MOVING_SHARE * n_identification]
    if low and not relaxed:
        return [f"few identification samples have the joint moving (|q̇| ≥ {options.min_speed} "
                f"rad/s): {', '.join(low)}"]
    return []


__all__ = [
    "ROTATION_EXCITATION_RAD_S",
    "ablated_motion",
    "check_excitation",
    "encoder_noise",
    "every_joint_levels",
    "filter_cutoffs",
    "identification_samples",
    "imu_bias_std",
    "limb_joints",
    "prior_parameters",
    "prior_urdf_text",
    "read_log",
    "robot_model",
    "rotates",
    "selected_limbs",
    "selection_levels",
    "topic_map",
]
