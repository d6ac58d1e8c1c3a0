"""How every legid command ends: one line on stderr and an exit code, never a traceback.

``legid-analyze``, ``legid-fleet``, ``legid-excite`` and ``legid-record`` share the rule: bad
usage exits 2, bad data 1, an interrupt 130, and a bug prints one line asking for a ``--debug``
run (which re-raises every error with its traceback).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Final

from legid.errors import LegidError, UsageError

EXIT_OK: Final = 0
EXIT_DATA: Final = 1
EXIT_USAGE: Final = 2
EXIT_INTERRUPTED: Final = 130

__all__ = ["EXIT_DATA", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE", "run_guarded"]


def run_guarded(program: str, body: Callable[[], int], *, debug: bool,
                message: Callable[[LegidError], str] = str) -> int:
    """Run ``body`` and return its exit code, or the code of the error it raised.

    Args:
        program: the command's name, which starts every error line (``legid-analyze``).
        body: the command's work; returns its exit code.
        debug: re-raise every error (the traceback) instead of printing one line.
        message: the line for a :class:`LegidError` (e.g. options spelled as flags).
    """
    try:
        return body()
    except UsageError as err:
        if debug:
            raise
        print(f"{program}: error: {message(err)}", file=sys.stderr)
        return EXIT_USAGE
    except LegidError as err:
        if debug:
            raise
        print(f"{program}: error: {message(err)}", file=sys.stderr)
        return EXIT_DATA
    except KeyboardInterrupt:
        print(f"{program}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as err:  # a bug, not bad input: one line, the traceback with --debug
        if debug:
            raise
        print(f"{program}: internal error: {type(err).__name__}: {err}; rerun with --debug "
              "and report the traceback", file=sys.stderr)
        return EXIT_DATA
