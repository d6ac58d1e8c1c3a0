"""A streamed log's survey blocks read and conditioned in forked worker processes, in order.

Pass 1 of a streamed log (``legid.streaming``) reads and conditions every block before any limb
is identified; the survey only counts and samples them, in order. The blocks' spans are known in
advance (consecutive spans of the same duration), so forked workers read and condition them
(each block on its own, exactly as here) while this process surveys the ones before: at most
:data:`AHEAD` blocks per worker are in flight, so the memory stays bounded. A block comes back
with its global offset unknown to the worker (it depends on the samples of the blocks before),
and is placed here.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from multiprocessing.pool import AsyncResult
from typing import TypeVar, cast

from legid.blocks import Block
from legid.parallel import can_fork, worker_signals

T = TypeVar("T")
#: Blocks in flight per worker.
AHEAD = 2
#: What the forked workers inherit: the function that makes the item of a span.
_MAKE: Callable[[int, int | None], tuple[Block, object]] | None = None


def _make(start: int, stop: int | None) -> tuple[Block, object]:
    assert _MAKE is not None
    return _MAKE(start, stop)


def blocks_in_order(make: Callable[[int, int | None], tuple[Block, T]],
                    spans: Sequence[tuple[int, int | None]], *, jobs: int
                    ) -> Iterator[tuple[Block, T]]:
    """``make(start, stop)`` for each span, in order, on up to ``jobs`` forked processes, each
    block's offset set from the core samples of the blocks before (``make`` gives the block of
    global index 0 at its core's first sample)."""
    global _MAKE
    n_samples = 0

    def placed(item: tuple[Block, T]) -> tuple[Block, T]:
        nonlocal n_samples
        block, extra = item
        block = dataclasses.replace(block, offset=block.offset + n_samples)
        n_samples += block.core.stop - block.core.start
        return block, extra

    workers = min(jobs, len(spans))
    if workers <= 1 or not can_fork():
        for start, stop in spans:
            yield placed(make(start, stop))
        return
    _MAKE = cast(Callable[[int, int | None], tuple[Block, object]], make)
    pool = multiprocessing.get_context("fork").Pool(workers, initializer=worker_signals)
    try:
        pending: deque[AsyncResult[tuple[Block, object]]] = deque()
        queued = iter(spans)
        for span in queued:
            pending.append(pool.apply_async(_make, span))
            if len(pending) >= AHEAD * workers:
                break
        while pending:
            item = pending.popleft().get()
            for span in queued:  # one more in flight for the one taken
                pending.append(pool.apply_async(_make, span))
                break
            yield placed(cast(tuple[Block, T], item))
        pool.close()
    finally:
        _MAKE = None
        pool.terminate()  # an error, Ctrl-C or SIGTERM here: the workers stop too
        pool.join()


__all__ = ["AHEAD", "blocks_in_order"]
