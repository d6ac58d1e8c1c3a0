"""What ``legid-analyze`` prints while it works: the first line at once, the setup as soon as the
log is read, each limb as it is identified, then the contact forces, the warnings and what was
written; on a terminal, a progress bar (rich) below them that disappears at the end.

Not a TTY: the same lines, flushed as they come, no bar. Quiet: nothing.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from types import TracebackType
from typing import TYPE_CHECKING, Any, TextIO

if TYPE_CHECKING:
    from legid.analysis import Analysis, LimbAnalysis, Setup
    from legid.contact_forces import FootForces


class LiveOutput:
    """Prints an analysis as it goes (a context manager: the bar ends with it).

    Args:
        quiet: print nothing.
        wide: full expressions, every method side by side (no fitting to the width).
        stream: where to print (default: ``sys.stdout``); the bar shows only when it is a TTY.
        incremental: print the limbs as they come (False: all at :meth:`finish`, e.g. when the
            analysis shown is a second one, as with ``identify_swing``).
        translate: applied to the warnings (the command line names its flags there).
    """

    def __init__(self, *, quiet: bool = False, wide: bool = False,
                 stream: TextIO | None = None, incremental: bool = True,
                 translate: Callable[[str], str] = str) -> None:
        self.quiet, self.wide, self.incremental = quiet, wide, incremental
        self.translate = translate
        self.stream = stream if stream is not None else sys.stdout
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._progress: Any = None
        self._task: Any = None
        self._printed: set[str] = set()
        self._source = ""

    def __enter__(self) -> LiveOutput:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._stop()

    def _print(self, text: str) -> None:
        if self.quiet or not text:
            return
        if self._progress is not None:
            from rich.text import Text

            self._progress.console.print(Text.from_ansi(text), soft_wrap=True)
        else:
            print(text, file=self.stream, flush=True)

    def _bar(self, description: str, total: float | None) -> None:
        """Show (or move) the bar: one task at a time, ``total`` None for a spinner."""
        if self.quiet or not self.tty:
            return
        if self._progress is None:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                SpinnerColumn,
                TextColumn,
                TimeElapsedColumn,
            )

            console = Console(file=self.stream, force_terminal=True)
            self._progress = Progress(SpinnerColumn(), TextColumn("{task.description}"),
                                      BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                                      console=console, transient=True)
            self._progress.start()
        if self._task is not None:
            self._progress.remove_task(self._task)
        self._task = self._progress.add_task(description, total=total)

    def _stop(self) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None

    def start(self, source: str) -> None:
        """Before any work: the first line, and the bar while the log is read."""
        from legid.terminal import format_start

        self._source = source
        self._print(format_start(source))
        self._bar("reading and conditioning the log", None)

    def setup(self, setup: Setup) -> None:
        """The log read: its setup line, and the bar over the limbs."""
        if not self.incremental:
            return
        from legid.terminal import format_setup, terminal_width

        self._print(format_setup(setup, width=None if self.wide else terminal_width()))
        if setup.limbs:
            self._bar("identifying limbs", len(setup.limbs))

    def limb(self, limb: LimbAnalysis) -> None:
        """A limb done: its tables."""
        if not self.incremental:
            return
        self._print("\n" + self._limb_text(limb))
        self._printed.add(limb.limb.name)
        if self._progress is not None and self._task is not None:
            self._progress.advance(self._task)

    def writing(self) -> None:
        """The analysis done: the bar while the outputs are written."""
        self._bar("writing outputs", None)

    def finish(self, analysis: Analysis, contact_forces: Mapping[str, FootForces] | None,
               lines: list[str], extra_warnings: tuple[str, ...] = (),
               extra_blocks: Sequence[str] = ()) -> None:
        """The end: limbs not printed yet, contact forces, warnings (the analysis's, then
        ``extra_warnings``), ``extra_blocks`` (e.g. a pooled run's sources), the outputs
        written."""
        from legid.terminal import format_contacts, format_setup, format_warnings, terminal_width

        self._stop()
        if not self.incremental:
            self._print(format_setup(analysis.setup,
                                     width=None if self.wide else terminal_width()))
        for name, limb in analysis.limbs.items():
            if name not in self._printed:
                self._print("\n" + self._limb_text(limb))
        if contact_forces:
            self._print("\n" + format_contacts(contact_forces))
        said = (*(self.translate(w) for w in analysis.warnings), *extra_warnings)
        if said:
            self._print("\n" + format_warnings(said))
        for block in extra_blocks:
            self._print("\n" + block)
        if lines:
            self._print("\n" + "\n".join(lines))

    def _limb_text(self, limb: LimbAnalysis) -> str:
        from legid.terminal import format_limb

        return format_limb(limb, wide=self.wide, color=self.tty)


__all__ = ["LiveOutput"]
