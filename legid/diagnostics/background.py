"""Write the ``.rrd`` in a forked process while the analysis identifies the limbs.

On a machine with two or more cores the diagnostics then cost little wall time: the child
imports rerun (~0.4 s) and logs the robot and every signal (the inputs stage of
:class:`legid.diagnostics.writer.RrdSession`) while the parent identifies the limbs; each limb's
analysis is sent as soon as it is done, and the child evaluates its torque predictions (unless
the analysis kept them) and logs its fits and parameters while the parent goes on with the
next; with the final results the child logs the summary and the blueprint and renames the file
into place.

The child is forked once the analysis is set up (``legid.analyze``'s ``on_conditioned``), so it
inherits the recording, the signals and the model without copying them. This module does not
import rerun: fork before this process uses rerun itself (Rerun warns against forking an
initialized SDK, rerun-io/rerun#6223; ``legid-analyze`` never imports it in the parent). Where
``fork`` is not available (:func:`can_write_in_background` is False), callers write in-process
with :func:`legid.diagnostics.write_rrd`.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import multiprocessing as mp
import os
import queue
import signal
import tempfile
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.reduction import ForkingPickler
from typing import TYPE_CHECKING, Any

from legid.analysis import Analysis, Conditioned, LimbAnalysis, Setup
from legid.diagnostics.paths import check_rrd_target
from legid.errors import LegidError, OutputError, UsageError
from legid.outputs import discard_pending, forget_pending

if TYPE_CHECKING:
    from legid.contact_forces import FootForces

#: Longest wait for the child after the results are sent [s] (it needs ~0.1 s per second of a
#: 1 kHz log; the limit only stops a hung child from hanging the command).
RESULT_TIMEOUT_S = 3600.0


#: Scheduling niceness added to the child (and the threads rerun starts in it): where the
#: cores are contended, the analysis goes first and the writer uses what is left.
CHILD_NICENESS = 10


class DiagnosticsError(LegidError):
    """The ``.rrd`` could not be written."""


def can_write_in_background() -> bool:
    """Whether this platform can fork the writer (Linux; not Windows; macOS by choice)."""
    return "fork" in mp.get_all_start_methods() and os.uname().sysname == "Linux"


@dataclass(frozen=True)
class _Results:
    """What the child needs beyond the inputs it inherited at the fork (the setup too: a
    re-analysis such as ``--identify-swing`` has its own options)."""

    setup: Setup
    limbs: Mapping[str, LimbAnalysis]
    warnings: tuple[str, ...]
    contact_forces: Mapping[str, FootForces]


class BackgroundRrdWriter:
    """An ``.rrd`` written by a forked child: :meth:`start` at conditioning, :meth:`finish`
    with the analysis (or :meth:`abort`).

    Usage::

        writer = BackgroundRrdWriter("out.rrd", force=True)
        try:
            analysis = analyze(log, options, on_conditioned=writer.start,
                               on_limb=writer.limb_done)
            writer.finish(analysis)
        finally:
            writer.abort()  # no-op after finish
    """

    def __init__(self, path: str | os.PathLike[str], *, force: bool = False,
                 mesh_paths: Sequence[str | os.PathLike[str]] = (),
                 full_rate: bool = False) -> None:
        self.path = os.fspath(check_rrd_target(path, force=force))
        self.force = force
        self._session_options = {"mesh_paths": tuple(os.fspath(p) for p in mesh_paths),
                                 "full_rate": full_rate}
        _probe_writable(self.path)  # fail now, not after the analysis
        self._process: Any = None
        self._conn: Connection | None = None
        self._submitted = False
        self._sent: set[str] = set()
        self._outbox: queue.Queue[bytes | memoryview | None] = queue.Queue()
        self._sender: threading.Thread | None = None

    def start(self, setup: Setup, inputs: Conditioned) -> None:
        """Fork the child, which starts logging the inputs at once (``analyze``'s
        ``on_conditioned``)."""
        if self._process is not None:
            return
        context = mp.get_context("fork")
        parent, child = context.Pipe()
        self._process = context.Process(
            target=_child_main,
            args=(child, parent, os.getpid(), setup, inputs, self.path, self.force,
                  self._session_options),
            name="legid-rrd", daemon=True,
        )
        self._process.start()
        child.close()
        self._conn = parent
        self._sender = threading.Thread(target=self._send_loop, args=(parent,),
                                        name="legid-rrd-sender", daemon=True)
        self._sender.start()

    def _post(self, message: tuple[str, object]) -> None:
        """Queue a message for the child (pickled now, so later changes do not leak in). A
        thread writes it: the pipe holds 64 kB, and the analysis must not wait for the child
        to read a limb's megabyte."""
        self._outbox.put(ForkingPickler.dumps(message))

    def _send_loop(self, conn: Connection) -> None:
        while (data := self._outbox.get()) is not None:
            try:
                conn.send_bytes(data)
            except OSError:  # the child died: wait() reports it; drain the rest
                continue

    def _stop_sender(self) -> None:
        if self._sender is not None:
            self._outbox.put(None)
            self._sender.join(timeout=RESULT_TIMEOUT_S)
            self._sender = None

    def limb_done(self, limb: LimbAnalysis) -> None:
        """Send one finished limb (``analyze``'s ``on_limb``): the child logs its fits and
        parameters while the next limb is identified."""
        if self._conn is not None:
            self._post(("limb", limb))
            self._sent.add(limb.limb.name)

    def submit(
        self, analysis: Analysis, contact_forces: Mapping[str, FootForces] | None = None
    ) -> None:
        """Send the results; the child writes them while the caller goes on (see :meth:`wait`).

        Raises:
            DiagnosticsError: the writer was never started.
        """
        if self._process is None or self._conn is None:
            raise DiagnosticsError("the .rrd writer was not started: the analysis did not reach "
                                   "conditioning")
        # Limbs the child already has go without their predictions (it logged them).
        limbs = {
            name: dataclasses.replace(limb, predictions=None) if name in self._sent else limb
            for name, limb in analysis.limbs.items()
        }
        results = _Results(analysis.setup, limbs, analysis.warnings, contact_forces or {})
        self._post(("results", results))
        self._submitted = True

    def wait(self) -> None:
        """Wait until the file is in place.

        Raises:
            DiagnosticsError: the child failed (its one-line message) or nothing was submitted.
            OutputError: the target appeared while the child wrote it (without ``force``).
            UsageError: the child found the target unusable (exists, not writable).
        """
        if self._conn is None or not self._submitted:
            raise DiagnosticsError("the .rrd writer has no results to write: call submit() first")
        self._stop_sender()
        try:
            ready = self._conn.poll(RESULT_TIMEOUT_S)
            kind, message = self._conn.recv() if ready else ("error", "timed out")
        except (EOFError, OSError):
            kind, message = "error", "the writer process died"
        self._close()
        if kind == "output":
            text, target, exists = message  # type: ignore[str-unpack]
            raise OutputError(str(text), target=str(target), exists=bool(exists))
        if kind == "usage":
            raise UsageError(message)
        if kind != "ok":
            raise DiagnosticsError(f"the .rrd was not written: {message}")

    def finish(
        self, analysis: Analysis, contact_forces: Mapping[str, FootForces] | None = None
    ) -> None:
        """:meth:`submit` then :meth:`wait`."""
        self.submit(analysis, contact_forces)
        self.wait()

    def abort(self) -> None:
        """Stop the child without writing (no-op when finished or never started)."""
        if self._conn is not None:
            self._post(("abort", None))
            if self._process is not None and self._sender is not None:
                self._outbox.put(None)
                self._sender.join(timeout=5)  # a child that does not read is terminated below
                self._sender = None
        self._close()

    def _close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._process is not None:
            self._process.join(timeout=30)
            if self._process.is_alive():
                self._process.terminate()
                self._process.join()
            self._process = None


def _probe_writable(path: str) -> None:
    """Create the target's folder and a temporary file in it, or raise :class:`UsageError`."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".legid-probe-"):
            pass
    except OSError as err:
        raise UsageError(f"cannot write {path}: {err.strerror}; choose a writable `rrd` path"
                         ) from err


def _child_main(conn: Connection, parent_end: Connection, parent_pid: int, setup: Setup,
                inputs: Conditioned, path: str, force: bool,
                session_options: Mapping[str, Any]) -> None:
    """The forked child: inputs now, results when they come, then link into place.

    It ends with its parent: it closes the parent's end of the pipe it inherited (so that the
    parent's exit is an end-of-file here), asks the kernel for SIGTERM when the parent dies
    (``PR_SET_PDEATHSIG``) and, on SIGTERM, removes its temporary file and exits.
    """
    parent_end.close()
    forget_pending()  # the parent's temporaries are the parent's; this one's are tracked
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's; it aborts the child

    def terminated(signum: int, frame: object) -> None:
        discard_pending()  # no rerun call here: it may be what was interrupted
        os._exit(128 + signum)

    signal.signal(signal.SIGTERM, terminated)
    _die_with_parent(parent_pid)
    with contextlib.suppress(OSError):
        os.nice(CHILD_NICENESS)  # the analysis keeps its core; rerun's threads get the rest
    try:
        from legid.diagnostics.writer import RrdSession

        session = RrdSession(path, force=force, **session_options)
        try:
            session.log_inputs(setup, inputs)
            kind, results = conn.recv()
            while kind == "limb":
                session.log_limb(results, setup, inputs)
                kind, results = conn.recv()
            if kind != "results":
                return
            analysis = Analysis(results.setup, results.limbs, results.warnings, inputs)
            session.log_results(analysis, None, results.contact_forces)
            session.commit()
        finally:
            session.discard()
        conn.send(("ok", ""))
    except OutputError as err:  # sent as its parts: the class does not unpickle
        _reply(conn, "output", (str(err), err.target, err.exists))
    except UsageError as err:
        _reply(conn, "usage", str(err))
    except LegidError as err:
        _reply(conn, "error", str(err))
    except EOFError:  # the parent went away: nothing to report to
        pass
    except Exception as err:  # reported to the parent as one line
        _reply(conn, "error", f"{type(err).__name__}: {err}")


_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int) -> None:
    """Have the kernel send SIGTERM to this process when its parent dies (Linux), and exit now
    if the parent already died (the fork and the request race)."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != parent_pid:
        os._exit(0)


def _reply(conn: Connection, kind: str, message: object) -> None:
    with contextlib.suppress(OSError):
        conn.send((kind, message))


__all__ = [
    "BackgroundRrdWriter",
    "DiagnosticsError",
    "can_write_in_background",
]
