"""The limbs of one whole log in parallel processes (``legid-analyze --jobs``).

Once the survey has fixed the setup, a whole log's limbs are independent: each
:class:`~legid.limb_identification.LimbIdentifier` reads the same conditioned signals and fills
its own accumulators. Forked worker processes (Linux) inherit those signals
without a copy and send back each limb's :class:`~legid.analysis.LimbAnalysis` (its results,
and its predictions when kept). The results are those of the serial run bit for bit: the same
code on the same arrays. Elsewhere than on Linux the limbs run here, one after the other.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Iterator

from legid.analysis import LimbAnalysis
from legid.blocks import Block
from legid.limb_identification import LimbIdentifier, with_predictions

#: What the forked workers inherit: the block, the identifiers, keep the predictions.
_TASK: tuple[Block, list[LimbIdentifier], bool] | None = None


def _limb(index: int) -> LimbAnalysis:
    """Identify limb ``index`` of :data:`_TASK` (in a worker, or here)."""
    assert _TASK is not None
    block, limb_identifiers, predictions = _TASK
    identifier = limb_identifiers[index]
    identifier.feed(block)
    analysis = identifier.result()
    if predictions:
        analysis = with_predictions(analysis, block, identifier.cache)
    return analysis


def _worker_signals() -> None:
    """In a worker: Ctrl-C is the parent's (it stops the workers), SIGTERM ends it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def can_fork() -> bool:
    """Whether the limbs can go to forked workers (Linux: fork is safe there)."""
    return "fork" in multiprocessing.get_all_start_methods() and os.uname().sysname == "Linux"


def whole_log_limbs(block: Block, limb_identifiers: list[LimbIdentifier], *, jobs: int,
                    predictions: bool) -> Iterator[LimbAnalysis]:
    """Each limb's analysis of the whole-log ``block``, in the order of ``limb_identifiers``,
    on up to ``jobs`` processes (1: here)."""
    global _TASK
    workers = min(jobs, len(limb_identifiers))
    _TASK = (block, limb_identifiers, predictions)
    try:
        if workers <= 1 or not can_fork():
            for index in range(len(limb_identifiers)):
                yield _limb(index)
            return
        pool = multiprocessing.get_context("fork").Pool(workers, initializer=_worker_signals)
        try:
            yield from pool.imap(_limb, range(len(limb_identifiers)))
            pool.close()
        finally:
            pool.terminate()  # an error, Ctrl-C or SIGTERM here: the workers stop too
            pool.join()
    finally:
        _TASK = None


__all__ = ["can_fork", "whole_log_limbs"]
