"""How a log is cut into blocks of conditioned signals, and what crosses their boundaries.

A whole-log analysis is one block that spans the log; a streamed one (``legid.streaming``) is
consecutive blocks. Every quantity is defined on the log's global sample index, so that both
give the same rows in the same order: inverse-dynamics rows in chunks aligned to multiples of
:data:`~legid.options.CHUNK_SAMPLES`, and acceleration-free windows laid greedily from the start
of each run of moving samples — a run that outlives a block is integrated up to its last whole
window inside the block's core and resumes in the next block there
(:func:`acceleration_free_segments`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.errors import IdentificationError
from legid.sample_selection import segments
from legid.signals import ConditionedSignals

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class Block:
    """Conditioned signals of a span of the log.

    Attributes:
        signals: the span's signals (local arrays; ``t_s`` counts from the log's first stamp).
        offset: global index of local sample 0.
        core: local samples this block owns (consecutive blocks' cores tile the log).
        exact: local samples whose values equal those of the whole log's conditioning (⊇ core;
            beyond it the block's own edges have moved the filters).
        last: the block ends the log.
    """

    signals: ConditionedSignals
    offset: int
    core: slice
    exact: slice
    last: bool

    @staticmethod
    def whole(signals: ConditionedSignals) -> Block:
        """The whole log as one block."""
        n = signals.t_s.shape[0]
        return Block(signals, 0, slice(0, n), slice(0, n), True)

    def global_slice(self, rows: slice) -> slice:
        """The global samples of the local ``rows``."""
        return slice(rows.start + self.offset, rows.stop + self.offset)

    @property
    def global_core(self) -> tuple[int, int]:
        """(first, stop) global indices of the core."""
        return self.offset + self.core.start, self.offset + self.core.stop


def acceleration_free_segments(
    block: Block,
    mask: BoolArray,
    carried: int | None,
    *,
    identification_end: int,
    min_length: int,
    window_starts: Callable[[FloatArray], IntArray],
) -> tuple[list[slice], int | None]:
    """The spans of the block to integrate with the acceleration-free form, and the carry.

    Runs of True in ``mask`` (the block's moving identification samples, local) that start in
    the block's core are integrated from their start; a run carried from the block before
    (``carried``: the global sample it resumes at) from there. A run whose end is in sight (it
    ends before the exact part does, the block is the log's last, or the identification part
    ends) is integrated whole; a run that goes on beyond the exact part is integrated up to its
    last window boundary inside the core, and the next block resumes it there.

    Args:
        block: the block.
        mask: (L,) local moving identification samples.
        carried: global sample where a run of the block before resumes, or None.
        identification_end: local index where the identification part ends.
        min_length: shortest run integrated [samples] (a resumed run is always integrated).
        window_starts: window boundaries of a run's times (``t_s`` (M,) -> (W + 1,) local
            indices, as ``legid.regressors.window_boundaries``).
    Returns:
        Local slices to integrate, in order, and the global sample the next block resumes at
        (None when no run is open).
    Raises:
        IdentificationError: the carried run is not in this block's exact part (the blocks'
            margins are too short for the filters).
    """
    lo, hi = block.exact.start, block.exact.stop
    c0, c1 = block.core.start, block.core.stop
    local_carry = None if carried is None else carried - block.offset
    consumed = local_carry is None
    out: list[slice] = []
    carry: int | None = None
    for run in segments(mask[lo:hi], min_length=1):
        a, b = run.start + lo, run.stop + lo
        if local_carry is not None and a <= local_carry < b:
            start, consumed = local_carry, True
        elif c0 <= a < c1 and (a > lo or block.offset + a == 0):
            start = a
        else:
            continue  # a run of the block before, or of the next
        if b < hi or block.last or b >= identification_end:  # the run's end is in sight
            if start != a or b - a >= min_length:
                out.append(slice(start, b))
            continue
        # The run goes on beyond what this block conditioned exactly: integrate its whole
        # windows up to the core's end; the next block resumes at the last boundary.
        real = window_starts(block.signals.t_s[start:b])[:-1]
        m = int(np.searchsorted(real, c1 - start, side="right")) - 1
        if m >= 1:
            out.append(slice(start, start + int(real[m]) + 1))
            start += int(real[m])
        carry = block.offset + start
    if not consumed:
        raise IdentificationError(
            f"the run of moving samples carried from the block before (sample {carried}) is "
            "not in this block's exact part; the blocks' margins are too short for the filters"
        )
    return out, carry


__all__ = ["Block", "acceleration_free_segments"]
