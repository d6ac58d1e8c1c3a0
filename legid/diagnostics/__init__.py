"""The ``.rrd`` of an analysis, for the Rerun viewer: the only package that imports rerun.

:func:`write_rrd` logs the robot animated with the recorded motion, raw and filtered joint
signals, measured vs predicted torques and residuals per method (Figs. 3–4), IMU signals, true
contact forces, every joint's held-out error, the base-parameter tables (estimates beside the
truth, condition numbers) and a Markdown summary, with a default blueprint, decimated for
display (:mod:`legid.diagnostics.decimation`). :class:`BackgroundRrdWriter` writes the same
file in a forked process while the analysis runs; a streamed log's is written block by block
after it (:mod:`legid.diagnostics.streamed`). Entity paths: :mod:`legid.diagnostics.paths`; the
views: :mod:`legid.diagnostics.blueprint`; see ``docs/diagnostics.md``.

Importing this package does not import rerun: :mod:`legid.diagnostics.paths` and
:mod:`legid.diagnostics.background` stay light, so that a process that only forks the writer
never loads it; ``write_rrd`` and the writer modules import it when first used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from legid.diagnostics.background import BackgroundRrdWriter, can_write_in_background
from legid.diagnostics.paths import default_rrd_path

if TYPE_CHECKING:
    from legid.diagnostics.writer import APPLICATION_ID, write_rrd

__all__ = [
    "APPLICATION_ID",
    "BackgroundRrdWriter",
    "can_write_in_background",
    "default_rrd_path",
    "write_rrd",
]


def __getattr__(name: str) -> Any:
    if name in ("write_rrd", "APPLICATION_ID"):
        from legid.diagnostics import writer

        return getattr(writer, name)
    raise AttributeError(f"module 'legid.diagnostics' has no attribute {name!r}")
