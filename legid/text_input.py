"""Small text inputs the user points to (a URDF, a topic map, a parameters JSON), read safely.

Each reader refuses, with an :class:`OptionError` naming the option, what is not a readable
regular UTF-8 text file: a missing path, a folder, a FIFO or device (opening one would block or
never end), a file larger than :data:`MAX_TEXT_BYTES`, binary content (NUL bytes) and
non-UTF-8 bytes. A leading UTF-8 byte-order mark is dropped.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

from legid.errors import OptionError

__all__ = ["MAX_TEXT_BYTES", "read_json_file", "read_text_file"]

MAX_TEXT_BYTES = 256 * 2**20
"""Largest text input accepted [bytes] (the largest URDF of example-robot-data is ~1 MB)."""


def read_text_file(path: str | os.PathLike[str], *, option: str, what: str) -> str:
    """The text of a user-given file.

    Args:
        path: the file.
        option: the option's Python name, for the error (e.g. ``"urdf"``).
        what: what the file should be, for the error (e.g. ``"a URDF file"``).

    Raises:
        OptionError: the path is not a regular, readable, UTF-8 text file of sensible size.
    """
    p = Path(path)
    try:
        info = p.stat()
    except OSError as err:
        raise OptionError(
            f"{p} cannot be read ({err.strerror}); expected {what}", option=option, value=str(p)
        ) from err
    if not stat.S_ISREG(info.st_mode):
        kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
        raise OptionError(f"{p} is not {what}: it is {kind}", option=option, value=str(p))
    if info.st_size > MAX_TEXT_BYTES:
        raise OptionError(
            f"{p} is not {what}: it is {info.st_size / 2**20:.0f} MB, more than the "
            f"{MAX_TEXT_BYTES // 2**20} MB accepted",
            option=option,
            value=str(p),
        )
    try:
        data = p.read_bytes()
    except OSError as err:
        raise OptionError(
            f"{p} cannot be read ({err.strerror}); expected {what}", option=option, value=str(p)
        ) from err
    nul = data.find(b"\x00")
    if nul >= 0:
        raise OptionError(
            f"{p} is not {what}: it is a binary file (it holds NUL bytes, the first at byte "
            f"{nul})",
            option=option,
            value=str(p),
        )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise OptionError(
            f"{p} is not {what}: it is not UTF-8 text (byte 0x{data[err.start]:02x} at offset "
            f"{err.start}); convert it to UTF-8",
            option=option,
            value=str(p),
        ) from err


def read_json_file(path: str | os.PathLike[str], *, option: str, what: str) -> Any:
    """The decoded JSON document of a user-given file (see :func:`read_text_file`).

    Raises:
        OptionError: unreadable, not text, or not valid JSON (with the line and column).
    """
    text = read_text_file(path, option=option, what=what)
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise OptionError(
            f"{path} is not {what}: invalid JSON ({err.msg} at line {err.lineno}, column "
            f"{err.colno})",
            option=option,
            value=str(path),
        ) from err
