"""The logs named on a command line: files, folders of logs, glob patterns.

A rosbag2 folder (it holds ``metadata.yaml``) is one log; any other folder stands for the logs
directly inside it (``*.mcap``, ``*.bag`` and rosbag2 folders, in name order). A name that is
not a path and contains ``*``, ``?`` or ``[`` is a glob pattern. Paths with a URL scheme
(``s3://``, ``gs://``, ...) are kept as given: they are opened where the work runs, through
``fsspec`` (``docs/fleet.md``).
"""

from __future__ import annotations

import contextlib
import glob
import os
import re
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

from legid.errors import OptionError

LOG_SUFFIXES = (".mcap", ".bag")
_URL = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*://")


def is_url(name: str) -> bool:
    """``name`` has a URL scheme (``s3://bucket/log.mcap``)."""
    return bool(_URL.match(name))


def is_log(path: Path) -> bool:
    """A log file by its suffix, or a rosbag2 folder."""
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.suffix in LOG_SUFFIXES


def logs_in(folder: Path) -> list[str]:
    """The logs directly inside ``folder``, in name order."""
    return [str(p) for p in sorted(folder.iterdir()) if is_log(p)]


def expand_logs(names: Sequence[str]) -> list[str]:
    """Every log ``names`` stand for, in order, each once.

    Raises:
        OptionError: a name matches nothing, or a folder holds no log.
    """
    out: list[str] = []
    for name in names:
        path = Path(name)
        if is_url(name):
            found = [name]
        elif path.is_dir() and not is_log(path):
            found = logs_in(path)
            if not found:
                raise OptionError(f"{name}: the folder holds no log (*.mcap, *.bag, rosbag2 "
                                  "folders): give logs or folders of logs",
                                  option="log", value=name)
        elif path.exists() or not any(c in name for c in "*?["):
            if not path.exists():
                raise OptionError(f"{name}: no such file or folder: give the path of a log",
                                  option="log", value=name)
            found = [name]
        else:
            found = sorted(glob.glob(name))
            if not found:
                raise OptionError(f"{name}: the pattern matches no file: give logs, folders of "
                                  "logs or a pattern that matches some", option="log",
                                  value=name)
        out.extend(found)
    unique = list(dict.fromkeys(os.path.normpath(p) if not is_url(p) else p for p in out))
    return unique




@contextlib.contextmanager
def local_copy(name: str) -> Iterator[str]:
    """A local path of the log ``name``: itself, or for a URL a temporary copy read through
    ``fsspec`` (removed afterwards). A rosbag2 folder URL is not supported.

    Raises:
        OptionError: fsspec is missing or cannot read ``name``.
    """
    if not is_url(name):
        yield name
        return
    try:
        import fsspec
    except ImportError as err:
        raise OptionError(f"{name}: reading a URL needs fsspec (pip install fsspec)",
                          option="log", value=name) from err
    suffix = Path(name.split("?")[0]).suffix
    with tempfile.TemporaryDirectory(prefix="legid-") as folder:
        local = os.path.join(folder, f"log{suffix}")
        try:
            with fsspec.open(name, "rb") as src, open(local, "wb") as dst:
                shutil.copyfileobj(src, dst, 1 << 20)
        except (OSError, ValueError, ImportError) as err:
            raise OptionError(f"{name}: cannot read it through fsspec ({err}): give a path or "
                              "URL the workers can read", option="log", value=name) from err
        yield local


__all__ = ["LOG_SUFFIXES", "expand_logs", "is_log", "is_url", "local_copy", "logs_in"]
