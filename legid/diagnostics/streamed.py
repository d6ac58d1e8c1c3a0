"""The ``.rrd`` of a log analyzed block by block (``--stream``), in memory that does not grow
with the log.

The identification needs the whole log before any method's torque prediction exists, so the
``.rrd`` is written after it, in one more pass over the log (``legid.streaming``): each block
of ``block_samples`` samples' worth of time is read with its margins, conditioned with the
filters the analysis chose, and its core logged at once: the robot's motion, raw and
filtered signals, IMU, true contacts, and the torque predictions of every method evaluated at
the kept samples only (:mod:`legid.diagnostics.decimation`: the same samples as the whole-log
``.rrd``, so a log gives the same file content streamed or not). Then the parameters, the
summary and the link into place. Only the block, its predictions and Rerun's write buffer are
in memory; the file grows by about 0.4 MB per second of a 16-joint 1 kHz log.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from legid.analysis import Analysis
from legid.blocks import Block
from legid.diagnostics.charts import log_limb_parameters
from legid.diagnostics.decimation import Display
from legid.diagnostics.series import Span, log_holdout_marker, log_torques
from legid.predictions import LimbPredictions
from legid.recording import Recording
from legid.signals import ConditionedSignals
from legid.streaming import StreamedBlocks

if TYPE_CHECKING:
    from legid.diagnostics.writer import RrdSession

_NS = 1_000_000_000
IntArray = NDArray[np.intp]


def take_rows(signals: ConditionedSignals, rows: IntArray) -> ConditionedSignals:
    """The conditioned signals at ``rows`` only (every per-sample array indexed)."""
    def pick(a: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
        return None if a is None else np.ascontiguousarray(a[rows])

    return dataclasses.replace(
        signals, t_ns=signals.t_ns[rows], t_s=signals.t_s[rows], q=signals.q[rows],
        dq=signals.dq[rows], ddq=signals.ddq[rows], tau=signals.tau[rows],
        omega=pick(signals.omega), omega_dot=pick(signals.omega_dot),
        specific_force=pick(signals.specific_force))


def blocks(source: StreamedBlocks) -> Iterator[tuple[Block, Recording, tuple[int | None,
                                                                          int | None]]]:
    """Consecutive blocks of ``block_samples`` samples' worth of time, each with its recording
    and the [start, stop) stamps its core owns (None: the log's start or end)."""
    assert source.block_samples is not None
    span_ns = int(source.block_samples / source.rate_hz * _NS)
    start, n_samples = source.start_ns, 0
    while True:
        stop = start + span_ns
        last = stop > source.stop_ns
        block, recording, _ = source.block(start, None if last else stop, n_samples)
        n_samples += block.core.stop - block.core.start
        yield block, recording, (None if start <= source.start_ns else start,
                                 None if last else stop)
        if last:
            return
        start = stop


def write_streamed(analysis: Analysis, session: RrdSession) -> None:
    """Write ``analysis`` (of a streamed log) through ``session``, block by block, and commit.

    Raises:
        RecordingError: the log changed since the analysis (a block no longer covers its
            stamps).
    """
    setup = analysis.setup
    try:
        source = StreamedBlocks(setup.source, setup.options)
        # The filters the analysis used (chosen on the same first block: the same settings).
        source.settings, source.imu_settings = setup.settings, setup.imu_settings
        source.joint_settings = setup.joint_settings
        display = Display(source.t0_ns, session.full_rate)
        session.log_robot(setup, source.first.recording)
        n_id = setup.n_identification
        first = True
        for block, recording, window in blocks(source):
            sig = block.signals
            span = Span(recording, sig, block.core, window, display)
            g0, g1 = block.global_core
            log_holdout_marker(
                session.rec, float(sig.t_s[block.core.start]) if first else None,
                float(sig.t_s[block.core.start + n_id - g0]) if g0 <= n_id < g1 else None)
            session.log_span(setup, span, first=first)
            kept = take_rows(sig, span.signal_rows())
            predictions = {
                name: LimbPredictions(
                    limb=name, joints=tuple(limb.limb.joints), t_s=kept.t_s,
                    measured=np.ascontiguousarray(kept.tau[:, limb.dynamics.columns]),
                    predicted=limb.dynamics.predict(kept, limb.prediction_parameters()),
                    n_identification=0)
                for name, limb in analysis.limbs.items()}
            log_torques(session.rec, predictions, style=first)
            session.rec.flush()  # the block is on disk: nothing of it stays in memory
            first = False
        for name, limb in analysis.limbs.items():
            log_limb_parameters(session.rec, name, limb)
        session.log_summary(analysis)
        session.commit()
    finally:
        session.discard()


__all__ = ["blocks", "take_rows", "write_streamed"]
