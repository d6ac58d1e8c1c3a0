"""Every file and folder the tools write, written atomically: the one output helper.

An output is built under a temporary name beside its target and committed by a rename, so a
failure or a signal never leaves a half-written file at the target. Without ``force`` the commit
*links* the temporary file to the target (``os.link`` fails if the target appeared meanwhile),
so an existing file is never replaced, even one another process created while this one was
writing. Outputs get ordinary permissions (``0o666`` / ``0o777`` for folders, less the umask),
not the ``0o600`` of ``mkstemp``.

Temporaries not yet committed are tracked, so that a signal handler can remove them
(:func:`discard_pending`).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from pathlib import Path
from types import TracebackType
from typing import IO, Literal

from legid.errors import OutputError

#: Temporary outputs of this process not yet committed or discarded.
_PENDING: set[Path] = set()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_target(
    path: str | os.PathLike[str], *, force: bool, kind: Literal["file", "folder"] = "file"
) -> Path:
    """The target path, checked before any work: not an existing output (unless ``force``),
    not a folder where a file is written (or the reverse), not a symbolic link, in a folder
    that exists or can be made.

    Raises:
        OutputError: the target cannot be written as asked.
    """
    text = os.fspath(path)
    if not text:
        raise OutputError("an output path is empty: give a file name", target="")
    target = Path(text)
    if target.is_symlink():
        raise OutputError(
            f"{target} is a symbolic link: give the path of a regular {kind}, not a link",
            target=text,
        )
    if kind == "file" and target.is_dir():
        raise OutputError(f"{target} is a folder: give the path of a file", target=text)
    if kind == "folder" and target.exists() and not target.is_dir():
        raise OutputError(f"{target} is a file: give the path of a folder", target=text)
    if target.exists() and not force:
        raise OutputError(f"{target} exists: choose another path or overwrite it (force)",
                          target=text, exists=True)
    parent = target.parent
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"cannot write {target}: {parent} is not a folder; choose a path in a "
                          "folder", target=text)
    return target


def probe_writable(path: str | os.PathLike[str]) -> None:
    """Create the target's folder and a temporary file in it, so that an unwritable output
    fails before the work, not after it.

    Raises:
        OutputError: the folder cannot be made or written.
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=target.parent, prefix=".legid-probe-"):
            pass
    except OSError as err:
        raise OutputError(f"cannot write {target}: {err.strerror or err}; choose a writable path",
                          target=str(target)) from err


class AtomicFile:
    """A file written under a temporary name and committed to ``target``.

    Usage::

        with AtomicFile("out.json", force=False) as out:
            out.temp.write_text(text)   # or pass out.temp to a library that writes a path
        # committed here; on an exception the temporary file is removed and the target untouched

    Args:
        target: the file to create.
        force: replace an existing file.
        suffix: suffix of the temporary name (``.tmp``).
    Raises:
        OutputError: see :func:`check_target`; the folder is not writable.
    """

    def __init__(self, target: str | os.PathLike[str], *, force: bool,
                 suffix: str = ".tmp") -> None:
        self.target = check_target(target, force=force)
        self.force = force
        try:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            fd, name = tempfile.mkstemp(prefix=f".{self.target.name}.", suffix=suffix,
                                        dir=self.target.parent)
        except OSError as err:
            raise OutputError(f"cannot write {self.target}: {err.strerror or err}; choose a "
                              "writable path", target=str(self.target)) from err
        os.close(fd)
        self.temp = Path(name)
        _PENDING.add(self.temp)
        self._done = False

    def open(self, mode: str = "w", **kwargs: object) -> IO[str] | IO[bytes]:
        """Open the temporary file (``"w"``, ``"wb"``, ...)."""
        return open(self.temp, mode, **kwargs)  # type: ignore[call-overload,no-any-return]

    def commit(self) -> Path:
        """Give the temporary file ordinary permissions and move it to the target.

        Raises:
            OutputError: without ``force``, the target appeared while this file was written.
        """
        if self._done:
            return self.target
        os.chmod(self.temp, 0o666 & ~_umask())
        if self.force:
            os.replace(self.temp, self.target)
        else:
            _link_without_replacing(self.temp, self.target)
        _PENDING.discard(self.temp)
        self._done = True
        return self.target

    def discard(self) -> None:
        """Remove the temporary file (no-op after :meth:`commit`)."""
        if not self._done:
            with contextlib.suppress(FileNotFoundError):
                self.temp.unlink()
            _PENDING.discard(self.temp)
            self._done = True

    def __enter__(self) -> AtomicFile:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        if kind is None:
            self.commit()
        else:
            self.discard()


class AtomicFolder:
    """A folder built under a temporary name and committed to ``target`` (e.g. a report).

    With ``force``, an existing target is replaced only when ``replaceable(target)`` says it is
    an earlier output of the same kind (or it is empty); anything else is refused.

    Raises:
        OutputError: see :func:`check_target`; a non-replaceable existing folder.
    """

    def __init__(self, target: str | os.PathLike[str], *, force: bool,
                 marker: str | None = None) -> None:
        self.target = check_target(target, force=force, kind="folder")
        self.force = force
        self.marker = marker
        if self.target.exists() and not self._replaceable():
            raise OutputError(
                f"{self.target} exists and is not an earlier output (no {marker}): refusing to "
                "replace it; choose another folder", target=str(self.target), exists=True,
            )
        try:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            self.temp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.",
                                              dir=self.target.parent))
        except OSError as err:
            raise OutputError(f"cannot write {self.target}: {err.strerror or err}; choose a "
                              "writable path", target=str(self.target)) from err
        _PENDING.add(self.temp)
        self._done = False

    def _replaceable(self) -> bool:
        if not any(self.target.iterdir()):
            return True
        return self.marker is not None and (self.target / self.marker).exists()

    def commit(self) -> Path:
        """Move the folder to the target (replacing an earlier output with ``force``)."""
        if self._done:
            return self.target
        os.chmod(self.temp, 0o777 & ~_umask())
        old: Path | None = None
        if self.target.exists():
            if not self.force:
                raise OutputError(f"{self.target} appeared while it was written; choose another "
                                  "path or overwrite it (force)", target=str(self.target),
                                  exists=True)
            old = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.old.",
                                        dir=self.target.parent))
            os.replace(self.target, old / "previous")
        os.rename(self.temp, self.target)
        _PENDING.discard(self.temp)
        self._done = True
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.target

    def discard(self) -> None:
        """Remove the temporary folder (no-op after :meth:`commit`)."""
        if not self._done:
            shutil.rmtree(self.temp, ignore_errors=True)
            _PENDING.discard(self.temp)
            self._done = True

    def __enter__(self) -> AtomicFolder:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        if kind is None:
            self.commit()
        else:
            self.discard()


def write_text(text: str, path: str | os.PathLike[str], *, force: bool) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; refuse an existing file unless ``force``."""
    with AtomicFile(path, force=force) as out:
        out.temp.write_text(text, encoding="utf-8")
    return out.target


def discard_pending() -> None:
    """Remove every temporary output of this process not yet committed (for signal handlers)."""
    for path in list(_PENDING):
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
        _PENDING.discard(path)


class Terminated(SystemExit):
    """SIGTERM turned into an exception, so that ``finally`` blocks and the context managers
    of unfinished outputs remove their temporaries (exit status 143, as the signal's)."""


def _terminated(signum: int, frame: object) -> None:
    raise Terminated(128 + signum)


def exit_cleanly_on_sigterm() -> None:
    """Make SIGTERM (what ``timeout`` and CI runners send) unwind like Ctrl-C: temporaries are
    removed and nothing half-written is committed. Call from the main thread of a command."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminated)


def forget_pending() -> None:
    """Forget the temporaries tracked so far without removing them: in a forked child, the
    ones it inherited are its parent's to remove."""
    _PENDING.clear()


def _link_without_replacing(temp: Path, target: Path) -> None:
    """Move ``temp`` to ``target`` unless ``target`` exists (checked by the kernel)."""
    try:
        os.link(temp, target)
    except FileExistsError:
        raise OutputError(f"{target} appeared while it was written; choose another path or "
                          "overwrite it (force)", target=str(target), exists=True) from None
    except OSError as err:
        if err.errno not in (errno.EPERM, errno.EXDEV, errno.ENOTSUP, errno.EOPNOTSUPP,
                             errno.EMLINK):
            raise
        # A filesystem without hard links: the check and the rename are two steps.
        if target.exists():
            raise OutputError(f"{target} appeared while it was written; choose another path "
                              "or overwrite it (force)", target=str(target), exists=True
                              ) from None
        os.rename(temp, target)
        return
    temp.unlink()


__all__ = [
    "AtomicFile",
    "AtomicFolder",
    "Terminated",
    "check_target",
    "discard_pending",
    "exit_cleanly_on_sigterm",
    "forget_pending",
    "probe_writable",
    "write_text",
]
