"""Long logs block by block, in memory that does not grow with the log (``stream``).

Two passes over an indexed MCAP file (``legid.io.mcap_index`` reads each block's time range,
with margins, from the chunks that hold it):

1. **Survey.** The first block chooses the filters (the bandwidth rule) and the encoder model;
   then every block is conditioned and surveyed (``legid.survey``): the log's sample count N,
   the identification part, the stamp of every block boundary, the gyro and each limb's moving
   samples, sampled exactly as the whole-log analysis samples them.
2. **Identification.** Blocks of ``block_samples`` samples (a multiple of the regressor chunk)
   are conditioned again and fed, in order, to each limb's ``LimbIdentifier``: the same rows, in
   the same order, as the whole-log analysis, then the same solve and the held-out errors.

A block's margins are longer than the reach of every filter (``Filter.reach_s``), the
moving-sample margin, the IMU's spline and one acceleration-free window, so that the block's
core is conditioned exactly as in the whole log. With the same filter settings the estimates
agree with the whole-log analysis's to round-off (``tests/test_streaming.py``). What differs:
the filter settings and the encoder step are chosen on the first block (give
``filter_settings``/``encoder_resolution`` to fix them), every-sample predictions are not kept
(no contact forces; the ``.rrd`` reads the log again, ``legid.diagnostics.streamed``), and a
joint clock that needs resampling is refused.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Iterator

import numpy as np

from legid import io
from legid.analysis import Conditioned
from legid.blocks import Block
from legid.errors import OptionError, RecordingError
from legid.options import STREAM_ABOVE_VALUES, AnalysisOptions, velocity_convention
from legid.recording import Recording
from legid.regressors import DEFAULT_WINDOW_S
from legid.schema import VelocityConvention
from legid.setup import (
    condition_explained,
    filter_cutoffs,
    limb_joints,
    read_log,
    topic_map,
)
from legid.signals.conditioning import MAX_JITTER_FRACTION, needs_resampling
from legid.survey import Survey

#: Samples of the IMU's cubic-spline resampling counted on both sides (its influence decays by
#: ~0.27 per sample: 1e-18 after 32).
SPLINE_SAMPLES = 32
_NS = 1_000_000_000


def streams(path: str | os.PathLike[str], options: AnalysisOptions) -> bool:
    """Whether the log is analyzed block by block (see ``AnalysisOptions.stream``).

    Raises:
        OptionError: ``stream="on"`` for a log that is not an indexed MCAP file, or with
            every-sample predictions asked for.
    """
    if options.stream == "off":
        return False
    index = io.log_index(path)
    if options.stream == "on":
        if index is None:
            raise OptionError(
                f"streaming (`stream='on'`) needs an indexed MCAP file (one with a chunk "
                f"index); {path} is not one: analyze it whole (`stream='auto'` or 'off')",
                option="stream", value="on",
            )
        if options.keep_predictions:
            raise OptionError(
                "every-sample predictions (the .rrd, the report's plots) need the whole log in "
                "memory: drop them or analyze it whole (`stream='off'`)",
                option="stream", value="on",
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


class StreamedBlocks:
    """An indexed MCAP log read block by block (a :class:`BlockSource`): its first block fixes
    the filters, the rate and the margins.

    Attributes:
        first: the first block's recording and conditioned signals.
        whole: None (the whole log is never in memory).
        block_samples: samples per block of the identification pass.
        rate_hz: the first block's sample rate [Hz].
        velocity_convention: the convention every block is conditioned with.
    """

    whole: Conditioned | None = None

    def __init__(self, path: str | os.PathLike[str], options: AnalysisOptions) -> None:
        index = io.log_index(path)
        if index is None:
            raise OptionError(f"{path} is not an indexed MCAP file: it cannot be streamed",
                              option="stream", value=options.stream)
        self.path = str(path)
        self.options = options
        self.block_samples: int | None = options.block_samples
        self.topics = topic_map(options)
        self.start_ns, self.stop_ns = index.start_ns, index.stop_ns
        span_ns = int(options.block_samples / self._rate_guess(index) * _NS)
        recording = self.read(index.start_ns, index.start_ns + span_ns)
        self._refuse_jitter(recording)
        self.velocity_convention: VelocityConvention = velocity_convention(
            options.velocity, recording.metadata)
        signals = condition_explained(
            recording, kind=options.filter, settings=options.filter_settings,
            velocity_convention=self.velocity_convention,
            joint_groups=limb_joints(recording, options), cutoffs=filter_cutoffs(options))
        self.first = Conditioned(recording, signals)
        self.rate_hz = signals.rate_hz
        self.settings, self.imu_settings = signals.settings, signals.imu_settings
        self.joint_settings = signals.joint_settings
        reach = max(f.reach_s(self.rate_hz) for f in signals.every_filter())
        support = max(f.support_s() for f in (signals.settings, *signals.joint_settings))
        guard_s = (2.0 * reach + support
                   + (SPLINE_SAMPLES + 2) / self.rate_hz)
        pad_s = guard_s + (options.window_s or DEFAULT_WINDOW_S) + 0.1
        self.t0_ns = int(recording.joints.t_ns[0])  # t_s counts from it
        self.guard_ns = math.ceil(guard_s * _NS)  # a block is exact this far from its edges
        self.pad_ns = math.ceil(pad_s * _NS)  # read margin on each side of a block's core

    def read(self, start_ns: int, stop_ns: int) -> Recording:
        """The messages logged in ``[start_ns, stop_ns]``."""
        return read_log(self.path, self.topics, (start_ns, stop_ns))

    def _rate_guess(self, index: io.LogIndex) -> float:
        """The joint rate [Hz]: from the summary's message counts, else from the first second."""
        joint_messages = sum(index.message_counts.get(t, 0)
                             for t in (self.topics or io.TopicMap()).joints)
        if joint_messages > 1 and index.duration_s > 0:
            return joint_messages / index.duration_s
        first = self.read(index.start_ns, index.start_ns + _NS)
        steps = np.diff(np.asarray(first.joints.t_ns, dtype=np.int64))
        if steps.size == 0:
            raise RecordingError(
                f"{self.path}: fewer than 2 joint samples in the first second; a streamed "
                "analysis needs the joint rate: analyze the log whole (`stream='off'`)",
                path=self.path,
            )
        return _NS / float(np.median(steps))

    def _refuse_jitter(self, recording: Recording) -> None:
        if needs_resampling(recording.joints.t_ns):
            raise RecordingError(
                f"{self.path}: the joint stamps jitter by more than "
                f"{100 * MAX_JITTER_FRACTION:.0f}% of the period, and a resampled clock cannot "
                "be cut into blocks; analyze the log whole (`stream='off'`)",
                path=self.path,
            )

    def block(self, first_ns: int, last_ns: int | None, first_index: int
              ) -> tuple[Block, Recording, int]:
        """The block whose core holds the stamps in ``[first_ns, last_ns)`` (None: to the log's
        end; ``first_ns`` ≤ start: from the log's start), its recording, and the local index of
        its core's first sample (whose global index is ``first_index``)."""
        at_start = first_ns <= self.start_ns
        at_end = last_ns is None or last_ns > self.stop_ns
        read_from = self.start_ns if at_start else first_ns - self.pad_ns
        read_to = self.stop_ns if last_ns is None or at_end else last_ns + self.pad_ns
        recording = self.read(read_from, read_to)
        self._refuse_jitter(recording)
        signals = condition_explained(
            recording, settings=self.settings, imu_settings=self.imu_settings,
            joint_settings=self.joint_settings or None,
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
                f"{self.pad_ns * 1e-9:.2f} s margin); analyze the log whole (`stream='off'`)",
                path=self.path,
            )
        return Block(signals, first_index - c0, slice(c0, c1), slice(x0, x1), at_end), \
            recording, c0

    def survey_blocks(self, jobs: int = 1) -> Iterator[tuple[Block, tuple[str, ...]]]:
        """Pass 1: consecutive blocks of ``block_samples`` samples' worth of time, with the
        reader's warnings, read and conditioned on up to ``jobs`` processes
        (``legid.block_parallel``)."""
        from legid.block_parallel import blocks_in_order

        def make(start: int, stop: int | None) -> tuple[Block, tuple[str, ...]]:
            block, recording, _ = self.block(start, stop, 0)
            return block, recording.warnings

        yield from blocks_in_order(make, self._spans(), jobs=jobs)

    def _spans(self) -> list[tuple[int, int | None]]:
        """The [start, stop) stamps [ns] of pass 1's blocks (None: to the log's end)."""
        assert self.block_samples is not None
        span_ns = int(self.block_samples / self.rate_hz * _NS)
        spans: list[tuple[int, int | None]] = []
        start = self.start_ns
        while start + span_ns <= self.stop_ns:
            spans.append((start, start + span_ns))
            start += span_ns
        spans.append((start, None))
        return spans

    def timed_blocks(self) -> Iterator[tuple[Block, Recording, tuple[int | None, int | None]]]:
        """Consecutive blocks of ``block_samples`` samples' worth of time, each with its
        recording and the [start, stop) stamps [ns] its core owns (None: the log's start or
        end)."""
        assert self.block_samples is not None
        span_ns = int(self.block_samples / self.rate_hz * _NS)
        start, n_samples = self.start_ns, 0
        while True:
            stop = start + span_ns
            last = stop > self.stop_ns
            block, recording, _ = self.block(start, None if last else stop, n_samples)
            n_samples += block.core.stop - block.core.start
            yield block, recording, (None if start <= self.start_ns else start,
                                     None if last else stop)
            if last:
                return
            start = stop

    def identify_blocks(self, survey: Survey) -> Iterator[Block]:
        """Pass 2: the blocks of exactly ``block_samples`` samples the survey's boundaries cut.

        Raises:
            RecordingError: a block holds another number of samples than on the first pass.
        """
        assert self.block_samples is not None
        n = survey.n_samples
        for k, first_ns in enumerate(survey.boundary_ns):
            g0 = k * self.block_samples
            last = g0 + self.block_samples >= n
            stop_ns = None if last else survey.boundary_ns[k + 1]
            block, _, c0 = self.block(self.start_ns if k == 0 else first_ns, stop_ns, g0)
            expected = min(self.block_samples, n - g0)
            if block.core.stop - c0 != expected:
                raise RecordingError(
                    f"block {k} of {self.path} holds {block.core.stop - c0} samples on the "
                    f"second pass, {expected} on the first; the log changed while it was read?",
                    path=self.path,
                )
            yield block


__all__ = ["StreamedBlocks", "streams"]
