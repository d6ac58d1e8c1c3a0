"""The limbs of one log in parallel processes (``legid-analyze --jobs``).

Once the survey has fixed the setup, a log's limbs are independent: each
:class:`~legid.limb_identification.LimbIdentifier` reads the same conditioned signals and fills
its own accumulators. Worker processes are forked (Linux), so they inherit the identifiers (and
a whole log's signals) without a copy, and send back each limb's
:class:`~legid.analysis.LimbAnalysis` (its results, and its predictions when kept).

- A whole log: a pool maps the limbs over the workers (:func:`whole_log_limbs`).
- A streamed log (:func:`streamed_limbs`): each worker owns some limbs for the whole pass. This
  process reads and conditions pass 2's blocks once and sends each block to every worker
  through a pipe (:data:`FEED_FROM_PARENT`; measured faster than every worker reading the log
  itself, ``docs/benchmarks.md``). Memory stays bounded: a send waits until the worker has taken
  the block before, so at most about two blocks per worker are alive.

The results are those of the serial run bit for bit: the same code on the same arrays, fed in the
same order. Elsewhere than on Linux the limbs run here, one after the other.
"""

from __future__ import annotations

import multiprocessing
import pickle
from collections.abc import Callable, Iterable, Iterator
from multiprocessing.connection import Connection
from typing import Any

from legid.analysis import LimbAnalysis
from legid.blocks import Block
from legid.limb_identification import LimbIdentifier, with_predictions
from legid.parallel import can_fork, worker_signals

#: What the forked workers inherit: the block, the identifiers, keep the predictions.
_TASK: tuple[Block, list[LimbIdentifier], bool] | None = None
#: A streamed log's workers inherit: the identifiers, pass 2's blocks, every worker's pipe ends.
_STREAM: tuple[list[LimbIdentifier], Callable[[], Iterable[Block]], list[Connection]] | None = None
#: A streamed log's blocks are read and conditioned once, here, and sent to the workers (True),
#: or each worker reads and conditions them itself (False).
FEED_FROM_PARENT = True
_END = b"end"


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
        pool = multiprocessing.get_context("fork").Pool(workers, initializer=worker_signals)
        try:
            yield from pool.imap(_limb, range(len(limb_identifiers)))
            pool.close()
        finally:
            pool.terminate()  # an error, Ctrl-C or SIGTERM here: the workers stop too
            pool.join()
    finally:
        _TASK = None


def _portable(error: BaseException) -> BaseException:
    """``error`` if it survives pickling, else a RuntimeError that names it."""
    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:  # any failure to round-trip
        return RuntimeError(f"{type(error).__name__}: {error}")


def _blocks_from(conn: Connection) -> Iterator[Block]:
    """The blocks the parent sends, until it says the end."""
    while (data := conn.recv_bytes()) != _END:
        block = pickle.loads(data)
        assert isinstance(block, Block)
        yield block


def _serve(worker: int, indices: list[int]) -> None:
    """A streamed log's worker: feed its limbs every block, then send their analyses (or the
    error; the parent's blocks are then drained so that it never waits on this worker)."""
    worker_signals()
    assert _STREAM is not None
    limb_identifiers, blocks, conns = _STREAM
    conn = conns[worker]
    for k, other in enumerate(conns):  # only the parent and this worker hold this pipe
        if k != worker:
            other.close()
    reply: tuple[str, Any]
    try:
        for block in _blocks_from(conn) if FEED_FROM_PARENT else blocks():
            for index in indices:
                limb_identifiers[index].feed(block)
        reply = ("ok", [limb_identifiers[index].result() for index in indices])
    except BaseException as error:  # handed to the parent, which raises it
        reply = ("error", _portable(error))
    conn.send(reply)
    if FEED_FROM_PARENT and reply[0] == "error":
        try:
            for _ in _blocks_from(conn):
                pass
        except (EOFError, OSError):
            pass
    conn.close()


def _reply(conn: Connection) -> list[LimbAnalysis]:
    """A worker's analyses; its error raised here."""
    try:
        kind, value = conn.recv()
    except EOFError:
        raise RuntimeError("a limb worker process ended without an answer (killed?)") from None
    if kind == "error":
        raise value
    assert isinstance(value, list)
    return value


def streamed_limbs(blocks: Callable[[], Iterable[Block]], limb_identifiers: list[LimbIdentifier],
                   *, jobs: int) -> Iterator[LimbAnalysis]:
    """Each limb's analysis of a log fed block by block (``blocks()``: pass 2's blocks, in
    order), in the order of ``limb_identifiers``, on up to ``jobs`` processes (1: here)."""
    global _STREAM
    workers = min(jobs, len(limb_identifiers))
    if workers <= 1 or not can_fork():
        for block in blocks():
            for identifier in limb_identifiers:
                identifier.feed(block)
        for identifier in limb_identifiers:
            yield identifier.result()
        return
    groups = [list(range(w, len(limb_identifiers), workers)) for w in range(workers)]
    pipes = [multiprocessing.Pipe() for _ in groups]
    _STREAM = (limb_identifiers, blocks, [child for _, child in pipes])
    context = multiprocessing.get_context("fork")
    processes = [context.Process(target=_serve, args=(w, g), daemon=True)
                 for w, g in enumerate(groups)]
    try:
        for process in processes:
            process.start()
        for _, child in pipes:
            child.close()
        conns = [parent for parent, _ in pipes]
        if FEED_FROM_PARENT:
            _send_blocks(blocks(), conns)
        analyses: dict[int, LimbAnalysis] = {}
        for conn, group in zip(conns, groups, strict=True):
            analyses.update(zip(group, _reply(conn), strict=True))
        for process in processes:
            process.join()
    finally:
        _STREAM = None
        for process in processes:
            if process.is_alive():
                process.terminate()  # an error, Ctrl-C or SIGTERM here: the workers stop too
                process.join()
        for parent, _ in pipes:
            parent.close()
    for index in range(len(limb_identifiers)):
        yield analyses[index]


def _send_blocks(blocks: Iterable[Block], conns: list[Connection]) -> None:
    """Send every block to every worker (pickled once); a worker's error is raised as soon as it
    is seen."""
    for block in blocks:
        data = pickle.dumps(block, protocol=pickle.HIGHEST_PROTOCOL)
        for conn in conns:
            if conn.poll():  # a worker answers before the end only with an error
                _reply(conn)
            try:
                conn.send_bytes(data)
            except OSError:  # the worker is gone: its error, or that it ended
                _reply(conn)
                raise
        del data
    for conn in conns:
        conn.send_bytes(_END)


__all__ = ["FEED_FROM_PARENT", "can_fork", "streamed_limbs", "whole_log_limbs"]
