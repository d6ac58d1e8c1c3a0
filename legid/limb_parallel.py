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

With the limbs' accelerometer-bias check (an :class:`~legid.bias_agreement.Agreement`:
``accel_bias="auto"`` and two limbs or more) every limb waits once its identification part is
solved; their b̂ are compared here (each worker sends its limbs' and receives the mode), each
limb is solved again with ``"off"`` when they disagree, and only then are the held-out rows
evaluated. A whole log's limbs then stay in the workers that solved them (not a pool).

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
from legid.bias_agreement import Agreement
from legid.blocks import Block
from legid.limb_identification import LimbIdentifier
from legid.parallel import can_fork, worker_signals
from legid.predictions import with_predictions

#: What the forked workers inherit: the block, the identifiers, keep the predictions.
_TASK: tuple[Block, list[LimbIdentifier], bool] | None = None
#: Workers that keep their limbs inherit: the identifiers, the blocks (read by the worker when it
#: is not fed), every worker's pipe end, whether the parent feeds the blocks, and the block to
#: predict on (a whole log's, with the predictions kept).
_STREAM: tuple[list[LimbIdentifier], Callable[[], Iterable[Block]], list[Connection], bool,
               Block | None] | None = None
#: A streamed log's blocks are read and conditioned once, here, and sent to the workers (True),
#: or each worker reads and conditions them itself (False).
FEED_FROM_PARENT = True
_END = b"end"


def _finished(identifier: LimbIdentifier, block: Block | None) -> LimbAnalysis:
    """The limb's analysis, with every method's prediction on ``block`` when given."""
    analysis = identifier.result()
    if block is not None:
        kept = block
        analysis = with_predictions(analysis, block, identifier.cache,
                                    lambda idx: identifier.bias_torques(kept, idx))
    return analysis


def _limb(index: int) -> LimbAnalysis:
    """Identify limb ``index`` of :data:`_TASK` (in a worker, or here)."""
    assert _TASK is not None
    block, limb_identifiers, predictions = _TASK
    limb_identifiers[index].feed(block)
    return _finished(limb_identifiers[index], block if predictions else None)


def _awaiting(limb_identifiers: list[LimbIdentifier], agreement: Agreement | None) -> None:
    """Every limb waits for the others' b̂ once solved when there is an ``agreement``."""
    for identifier in limb_identifiers:
        identifier.awaits_mode = agreement is not None


def _agree(limb_identifiers: list[LimbIdentifier], agreement: Agreement) -> None:
    """Every limb's b̂ compared, each limb then finished with the mode chosen."""
    mode = agreement.mode([identifier.accel_bias for identifier in limb_identifiers])
    for identifier in limb_identifiers:
        identifier.decide(mode)


def whole_log_limbs(block: Block, limb_identifiers: list[LimbIdentifier], *, jobs: int,
                    predictions: bool, agreement: Agreement | None = None
                    ) -> Iterator[LimbAnalysis]:
    """Each limb's analysis of the whole-log ``block``, in the order of ``limb_identifiers``,
    on up to ``jobs`` processes (1: here); with an ``agreement``, the limbs' b̂ compared
    before their held-out rows."""
    global _TASK
    _awaiting(limb_identifiers, agreement)
    workers = min(jobs, len(limb_identifiers))
    kept = block if predictions else None
    if workers > 1 and can_fork() and agreement is not None:
        yield from _in_workers(lambda: iter((block,)), limb_identifiers, workers, agreement,
                               feed=False, predict=kept)
        return
    if workers <= 1 or not can_fork():
        if agreement is None:
            _TASK = (block, limb_identifiers, predictions)
            try:
                for index in range(len(limb_identifiers)):
                    yield _limb(index)
            finally:
                _TASK = None
            return
        for identifier in limb_identifiers:
            identifier.feed(block)
        _agree(limb_identifiers, agreement)
        for identifier in limb_identifiers:
            yield _finished(identifier, kept)
        return
    _TASK = (block, limb_identifiers, predictions)
    try:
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
    """A worker that keeps its limbs: feed them every block (the limbs' b̂ sent and the mode
    received once they are solved), then send their analyses (or the error; the parent's blocks
    are then drained so that it never waits on this worker)."""
    worker_signals()
    assert _STREAM is not None
    limb_identifiers, blocks, conns, fed, predict = _STREAM
    conn = conns[worker]
    for k, other in enumerate(conns):  # only the parent and this worker hold this pipe
        if k != worker:
            other.close()
    mine = [limb_identifiers[index] for index in indices]
    reply: tuple[str, Any]
    try:
        for block in _blocks_from(conn) if fed else blocks():
            for identifier in mine:
                identifier.feed(block)
            if any(identifier.awaiting for identifier in mine):
                conn.send(("bias", [identifier.accel_bias for identifier in mine]))
                mode = _receive(conn, "mode")
                for identifier in mine:
                    identifier.decide(mode)
        reply = ("ok", [_finished(identifier, predict) for identifier in mine])
    except BaseException as error:  # handed to the parent, which raises it
        reply = ("error", _portable(error))
    conn.send(reply)
    if fed and reply[0] == "error":
        try:
            for _ in _blocks_from(conn):
                pass
        except (EOFError, OSError):
            pass
    conn.close()


def _receive(conn: Connection, kind: str) -> Any:
    """The value of the next message, which must be of ``kind``; an error sent raised here."""
    try:
        got, value = conn.recv()
    except EOFError:
        raise RuntimeError("a limb worker process ended without an answer (killed?)") from None
    if got == "error":
        raise value
    assert got == kind, (got, kind)
    return value


def _reply(conn: Connection) -> list[LimbAnalysis]:
    """A worker's analyses; its error raised here."""
    value = _receive(conn, "ok")
    assert isinstance(value, list)
    return value


def streamed_limbs(blocks: Callable[[], Iterable[Block]], limb_identifiers: list[LimbIdentifier],
                   *, jobs: int, agreement: Agreement | None = None
                   ) -> Iterator[LimbAnalysis]:
    """Each limb's analysis of a log fed block by block (``blocks()``: pass 2's blocks, in
    order), in the order of ``limb_identifiers``, on up to ``jobs`` processes (1: here); with
    an ``agreement``, the limbs' b̂ compared before their held-out rows."""
    _awaiting(limb_identifiers, agreement)
    workers = min(jobs, len(limb_identifiers))
    if workers <= 1 or not can_fork():
        for block in blocks():
            for identifier in limb_identifiers:
                identifier.feed(block)
            if agreement is not None and any(i.awaiting for i in limb_identifiers):
                _agree(limb_identifiers, agreement)
        for identifier in limb_identifiers:
            yield identifier.result()
        return
    yield from _in_workers(blocks, limb_identifiers, workers, agreement, feed=FEED_FROM_PARENT,
                           predict=None)


def _in_workers(blocks: Callable[[], Iterable[Block]], limb_identifiers: list[LimbIdentifier],
                workers: int, agreement: Agreement | None, *, feed: bool,
                predict: Block | None) -> Iterator[LimbAnalysis]:
    """Each limb's analysis from ``workers`` forked processes that keep their limbs (``feed``:
    this process sends them the blocks; ``predict``: the block to predict on)."""
    global _STREAM
    groups = [list(range(w, len(limb_identifiers), workers)) for w in range(workers)]
    pipes = [multiprocessing.Pipe() for _ in groups]
    _STREAM = (limb_identifiers, blocks, [child for _, child in pipes], feed, predict)
    context = multiprocessing.get_context("fork")
    processes = [context.Process(target=_serve, args=(w, g), daemon=True)
                 for w, g in enumerate(groups)]
    try:
        for process in processes:
            process.start()
        for _, child in pipes:
            child.close()
        conns = [parent for parent, _ in pipes]
        exchange = None if agreement is None else _Exchange(conns, groups, agreement)
        if feed:
            _send_blocks(blocks(), conns, exchange,
                         limb_identifiers[0].setup.n_identification)
        elif exchange is not None:
            exchange()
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


class _Exchange:
    """The workers' limbs' b̂ received, in the limbs' order, and the mode sent back."""

    def __init__(self, conns: list[Connection], groups: list[list[int]],
                 agreement: Agreement) -> None:
        self.conns, self.groups, self.agreement = conns, groups, agreement

    def __call__(self) -> None:
        estimates: dict[int, Any] = {}
        for conn, group in zip(self.conns, self.groups, strict=True):
            estimates.update(zip(group, _receive(conn, "bias"), strict=True))
        mode = self.agreement.mode([estimates[index] for index in sorted(estimates)])
        for conn in self.conns:
            conn.send(("mode", mode))


def _send_blocks(blocks: Iterable[Block], conns: list[Connection], exchange: _Exchange | None,
                 n_identification: int) -> None:
    """Send every block to every worker (pickled once); once the identification part is sent,
    the b̂ ``exchange`` before the next block (read and conditioned while the workers solve); a
    worker's error is raised as soon as it is seen."""
    solved = False  # the workers' limbs are solved (or solving) and wait for the mode
    for block in blocks:
        data = pickle.dumps(block, protocol=pickle.HIGHEST_PROTOCOL)
        if solved and exchange is not None:
            exchange()
            exchange = None
        for conn in conns:
            if conn.poll():  # a worker answers before the end only with an error
                _reply(conn)
            try:
                conn.send_bytes(data)
            except OSError:  # the worker is gone: its error, or that it ended
                _reply(conn)
                raise
        del data
        solved = solved or block.global_core[1] >= n_identification
    if solved and exchange is not None:
        exchange()
    for conn in conns:
        conn.send_bytes(_END)


__all__ = ["FEED_FROM_PARENT", "can_fork", "streamed_limbs", "whole_log_limbs"]
