"""Long logs block by block, in memory that does not grow with the log (``--stream``).

Two passes over an indexed MCAP file (``legid.io.mcap_index`` reads each block's time range,
with margins, from the chunks that hold it):

1. **Survey.** The first block chooses the filters (the bandwidth rule) and the encoder model;
   then every block is conditioned and its core (the samples it owns) counted, so that the
   log's sample count N, the identification part and the stamp of every block boundary are
   known; the gyro and each limb's moving samples are sampled for the body-rotation test and the
   base parameters, exactly as the whole-log analysis samples them (``StrideSample``).
2. **Identification.** Blocks of ``block_samples`` samples (a multiple of the regressor chunk)
   are conditioned again and fed, in order, to each limb's ``LimbIdentifier``: the same rows, in
   the same order, as the whole-log analysis, then the same solve and the held-out errors.

A block's margins are longer than the reach of every filter (the Savitzky–Golay half window;
the Kalman/RTS smoother's impulse response down to 1e-12), the moving-sample margin, the IMU's
spline and one acceleration-free window, so that the block's core is conditioned exactly as in
the whole log. With the same filter settings the estimates agree with the whole-log analysis's
to round-off (``tests/test_streaming.py``). What differs: the filter settings and the encoder
step are chosen on the first block (give ``--filter-settings``/``--encoder-resolution`` to fix
them), every-sample predictions are not kept (so no ``.rrd``, no contact forces), and a joint
clock that needs resampling is refused.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from legid import io
from legid.analysis_types import Analysis, AnalysisOptions, LimbAnalysis
from legid.errors import RecordingError, UsageError
from legid.limb_identification import (
    DEFAULT_WINDOW_S,
    Block,
    FloatArray,
    IntArray,
    LimbIdentifier,
    RunContext,
    StrideSample,
    filter_support_s,
    moving_mask,
    structure_values,
)
from legid.model import Limb, RobotModel
from legid.pipeline import (
    collect,
    encoder_noise,
    encoder_steps,
    identification_samples,
    limb_identifier,
    robot_model,
    rotates,
    selected_limbs,
    topic_map,
    velocity_convention_of,
)
from legid.recording import Recording
from legid.schema import VELOCITY_BACKWARD_DIFFERENCE
from legid.signals import ConditionedSignals, FilterSettings, condition, differentiate
from legid.signals.conditioning import MAX_JITTER_FRACTION, needs_resampling

#: Relative size below which a Kalman/RTS smoother's impulse response counts as zero.
INFLUENCE_RTOL = 1e-12
#: Samples of the IMU's cubic-spline resampling counted on both sides (its influence decays by
#: ~0.27 per sample: 1e-18 after 32).
SPLINE_SAMPLES = 32
_NS = 1_000_000_000


def influence_s(settings: FilterSettings, rate_hz: float) -> float:
    """How far [s] one sample moves the filter's value and derivatives: the Savitzky–Golay half
    window, or where the smoother's impulse response falls below :data:`INFLUENCE_RTOL`."""
    if settings.method == "savgol":
        return (settings.window_samples(rate_hz) // 2 + 1) / rate_hz
    half = int(min(2_000_000, max(1000, 40 * rate_hz / settings.cutoff_hz(rate_hz))))
    impulse = np.zeros(2 * half + 1)
    impulse[half] = 1.0
    d = differentiate(impulse, rate_hz, settings)
    reach = 0
    for response in (d.value, d.first, d.second):
        big = np.flatnonzero(np.abs(response) > INFLUENCE_RTOL * np.max(np.abs(response)))
        reach = max(reach, int(np.max(np.abs(big - half))))
    return (reach + 1) / rate_hz


@dataclass(frozen=True)
class _Plan:
    """What the survey fixes for every block."""

    path: str
    options: AnalysisOptions
    topics: io.TopicMap | None
    settings: FilterSettings
    imu_settings: FilterSettings | None
    velocity_convention: str
    rate_hz: float
    t0_ns: int  # the log's first joint stamp (t_s counts from it)
    start_ns: int  # first and last log times of the file
    stop_ns: int
    guard_ns: int  # a block's signals are exact this far from its read edges
    pad_ns: int  # read margin on each side of a block's core

    def read(self, start_ns: int, stop_ns: int) -> Recording:
        return _read(self.path, self.topics, start_ns, stop_ns)

    def block(self, first_ns: int, last_ns: int | None, first_index: int | None = None
              ) -> tuple[Block, Recording, int]:
        """The block whose core holds the stamps in ``[first_ns, last_ns)`` (None: to the log's
        end; ``first_ns`` ≤ start: from the log's start), its recording, and the local index of
        its core's first sample."""
        at_start = first_ns <= self.start_ns
        at_end = last_ns is None or last_ns > self.stop_ns
        read_from = self.start_ns if at_start else first_ns - self.pad_ns
        read_to = self.stop_ns if last_ns is None or at_end else last_ns + self.pad_ns
        recording = self.read(read_from, read_to)
        _refuse_jitter(recording, self.path)
        signals = condition(
            recording, settings=self.settings, imu_settings=self.imu_settings,
            velocity_convention=self.velocity_convention,
        )
        t_s = (signals.t_ns - self.t0_ns).astype(np.float64) * 1e-9  # as condition() counts
        signals = dataclasses.replace(signals, t_s=t_s)
        t = signals.t_ns
        c0 = 0 if at_start else int(np.searchsorted(t, first_ns))
        c1 = t.shape[0] if last_ns is None or at_end else int(np.searchsorted(t, last_ns))
        x0 = 0 if at_start else int(np.searchsorted(t, read_from + self.guard_ns))
        x1 = t.shape[0] if at_end else int(np.searchsorted(t, read_to - self.guard_ns))
        if not (x0 <= c0 <= c1 <= x1) or c1 == c0:
            raise RecordingError(
                f"the block of stamps {first_ns}..{last_ns} ns is not covered by the messages "
                f"logged around it (the header stamps and the log times differ by more than the "
                f"{self.pad_ns * 1e-9:.2f} s margin); analyze the log whole (--stream off)",
                path=self.path,
            )
        offset = (first_index if first_index is not None else 0) - c0
        return Block(signals, offset, slice(c0, c1), slice(x0, x1), at_end), recording, c0


@dataclass
class _Survey:
    """What the first pass found."""

    n_samples: int
    boundary_ns: list[int]  # stamp of every global multiple of block_samples
    last_ns: int
    rotation: StrideSample
    structure: dict[str, StrideSample]
    moving_runs: dict[str, list[tuple[int, int]]]
    warnings: list[str]

    def moving_identification(self, limb: str, n_identification: int) -> int:
        return sum(max(0, min(b, n_identification) - a) for a, b in self.moving_runs[limb])


def analyze_streamed(
    path: str | os.PathLike[str],
    options: AnalysisOptions,
    *,
    on_limb: Callable[[LimbAnalysis], None] | None = None,
) -> Analysis:
    """:func:`legid.pipeline.analyze` block by block (see the module docstring)."""
    index = io.log_index(path)
    if index is None:
        raise UsageError(f"{path} is not an indexed MCAP file: it cannot be streamed")
    plan, first_recording, first_signals = _plan(str(path), options, index)
    model = robot_model(first_recording, options)
    limbs = selected_limbs(model, options) if options.methods else ()
    survey = _survey(plan, limbs, model)
    n = survey.n_samples
    n_identification = identification_samples(n, options, str(path))
    has_imu = first_signals.omega is not None
    body_rotates = rotates(survey.rotation, options, n_identification, has_imu)
    backward = plan.velocity_convention == VELOCITY_BACKWARD_DIFFERENCE
    ctx = RunContext(
        model=model, options=options, n_samples=n, n_identification=n_identification,
        rate_hz=plan.rate_hz, body_rotates=body_rotates, backward_velocity=backward,
        joint_names=first_signals.joint_names, has_imu=has_imu, truth=first_recording.truth,
        encoder=encoder_noise(first_recording, first_signals, options, backward),
    )
    identifiers: list[LimbIdentifier] = [
        limb_identifier(ctx, limb, survey.structure[limb.name],
                        survey.moving_identification(limb.name, n_identification))
        for limb in limbs
    ]
    if identifiers:
        _identify(plan, survey, identifiers)
    warnings = list(dict.fromkeys([*model.warnings, *survey.warnings]))
    results: dict[str, LimbAnalysis] = {}
    for identifier in identifiers:
        collect(identifier.result(), results, warnings, on_limb)
    return Analysis(
        source=str(path),
        options=options,
        recording=first_recording,
        model=model,
        signals=first_signals,
        n_identification=n_identification,
        limbs=results,
        body_rotates=body_rotates,
        warnings=tuple(warnings),
        encoder_step=encoder_steps(ctx.encoder, first_signals.joint_names),
        n_samples=n,
        duration_s=(survey.last_ns - int(first_signals.t_ns[0])) * 1e-9,
        streamed=True,
    )


def _read(path: str, topics: io.TopicMap | None, start_ns: int, stop_ns: int) -> Recording:
    """The messages logged in ``[start_ns, stop_ns]``; the commanded torques only when the joint
    states carry no effort (as the whole-log analysis reads them)."""
    recording = io.read_recording(path, topics=topics, commanded=False,
                                  time_range=(start_ns, stop_ns))
    if recording.joints.effort is None:
        recording = io.read_recording(path, topics=topics, time_range=(start_ns, stop_ns))
    return recording


def _rate_guess(path: str, topics: io.TopicMap | None, index: io.LogIndex) -> float:
    """The joint rate [Hz]: from the summary's message counts, else from the first second."""
    joint_messages = sum(index.message_counts.get(t, 0)
                         for t in (topics or io.TopicMap()).joints)
    if joint_messages > 1 and index.duration_s > 0:
        return joint_messages / index.duration_s
    first = _read(path, topics, index.start_ns, index.start_ns + _NS)
    steps = np.diff(np.asarray(first.joints.t_ns, dtype=np.int64))
    if steps.size == 0:
        raise RecordingError(
            f"{path}: fewer than 2 joint samples in the first second; a streamed analysis needs "
            "the joint rate: analyze the log whole (--stream off)",
            path=path,
        )
    return _NS / float(np.median(steps))


def _plan(path: str, options: AnalysisOptions, index: io.LogIndex
          ) -> tuple[_Plan, Recording, ConditionedSignals]:
    """Filters, rate and margins from the first block of the log."""
    topics = topic_map(options)
    span_ns = int(options.block_samples / _rate_guess(path, topics, index) * _NS)
    recording = _read(path, topics, index.start_ns, index.start_ns + span_ns)
    _refuse_jitter(recording, path)
    convention = velocity_convention_of(recording, options)
    signals = condition(recording, method=options.filter, settings=options.filter_settings,
                        velocity_convention=convention)
    rate = signals.rate_hz
    reach = influence_s(signals.settings, rate)
    if signals.imu_settings is not None:
        reach = max(reach, influence_s(signals.imu_settings, rate))
    guard_s = 2.0 * reach + filter_support_s(signals) + (SPLINE_SAMPLES + 2) / rate
    pad_s = guard_s + (options.window_s or DEFAULT_WINDOW_S) + 0.1
    plan = _Plan(
        path, options, topics, signals.settings, signals.imu_settings, convention, rate,
        t0_ns=int(recording.joints.t_ns[0]), start_ns=index.start_ns, stop_ns=index.stop_ns,
        guard_ns=math.ceil(guard_s * _NS), pad_ns=math.ceil(pad_s * _NS),
    )
    return plan, recording, signals


def _refuse_jitter(recording: Recording, path: str) -> None:
    if needs_resampling(recording.joints.t_ns):
        raise RecordingError(
            f"{path}: the joint stamps jitter by more than {100 * MAX_JITTER_FRACTION:.0f}% of "
            "the period, and a resampled clock cannot be cut into blocks; analyze the log "
            "whole (--stream off)",
            path=path,
        )


def _survey(plan: _Plan, limbs: tuple[Limb, ...], model: RobotModel) -> _Survey:
    """Pass 1: count the samples, sample the gyro and each limb's moving samples."""
    options = plan.options
    block_samples = options.block_samples
    span_ns = int(block_samples / plan.rate_hz * _NS)
    survey = _Survey(0, [], 0, StrideSample(), {limb.name: StrideSample() for limb in limbs},
                     {limb.name: [] for limb in limbs}, [])
    start = plan.start_ns
    while True:
        stop = start + span_ns
        last = stop > plan.stop_ns
        block, recording, _ = plan.block(start, None if last else stop, survey.n_samples)
        survey.warnings.extend(recording.warnings)
        if survey.n_samples == 0 or last:  # inner blocks' edges are not the log's
            survey.warnings.extend(block.signals.warnings)
        core = block.core
        t = block.signals.t_ns[core]
        g = survey.n_samples + np.arange(t.shape[0])
        survey.boundary_ns.extend(int(x) for x in t[g % block_samples == 0])
        survey.n_samples += t.shape[0]
        survey.last_ns = int(t[-1])
        if block.signals.omega is not None:
            survey.rotation.add(g, {"omega": block.signals.omega[core]})
        for limb in limbs:
            moving = moving_mask(block, limb, options, plan.rate_hz)[core]
            local = core.start - int(g[0])  # global index + local = the block's row

            def values(rows: IntArray, limb: Limb = limb, local: int = local,
                       block: Block = block) -> dict[str, FloatArray]:
                return structure_values(block, limb, options, model, rows + local)

            survey.structure[limb.name].add(np.flatnonzero(moving) + g[0], values)
            padded = np.concatenate(([False], moving, [False])).astype(np.int8)
            edges = np.flatnonzero(np.diff(padded))
            survey.moving_runs[limb.name].extend(
                (int(g[0] + a), int(g[0] + b)) for a, b in zip(edges[::2], edges[1::2],
                                                                 strict=True)
            )
        if last:
            return survey
        start = stop


def _identify(plan: _Plan, survey: _Survey, identifiers: list[LimbIdentifier]) -> None:
    """Pass 2: feed every block, in order, to every limb."""
    block_samples = plan.options.block_samples
    n = survey.n_samples
    for k, first_ns in enumerate(survey.boundary_ns):
        g0 = k * block_samples
        last = g0 + block_samples >= n
        stop_ns = None if last else survey.boundary_ns[k + 1]
        block, _, c0 = plan.block(plan.start_ns if k == 0 else first_ns, stop_ns, g0)
        expected = min(block_samples, n - g0)
        if block.core.stop - c0 != expected:
            raise RecordingError(
                f"block {k} of {plan.path} holds {block.core.stop - c0} samples on the second "
                f"pass, {expected} on the first; the log changed while it was read?",
                path=plan.path,
            )
        for identifier in identifiers:
            identifier.feed(block)
