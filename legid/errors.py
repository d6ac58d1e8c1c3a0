"""The exceptions legid raises.

One root, :class:`LegidError`; every subclass carries the data that explains it. Messages say
what was expected, what was found and what to do, on one line, so that the command-line tools
can print them as they are.
"""

from __future__ import annotations


class LegidError(Exception):
    """Root of every error legid raises on purpose."""


class UsageError(LegidError):
    """The caller asked for something that cannot work: an option, an argument, an output."""


class OptionError(UsageError):
    """An option has a value that cannot work.

    Attributes:
        option: the option's name as ``AnalysisOptions`` (or the command's function) spells it,
            e.g. ``"min_speed"``; the command-line tools translate it into their flag.
        value: the value given.
    """

    def __init__(self, message: str, *, option: str, value: object = None) -> None:
        super().__init__(message)
        self.option = option
        self.value = value


class OutputError(UsageError):
    """An output cannot be written where it was asked (exists, is a folder, not writable).

    Attributes:
        target: the output's path.
        exists: the target exists (and replacing it was not asked).
    """

    def __init__(self, message: str, *, target: str, exists: bool = False) -> None:
        super().__init__(message)
        self.target = target
        self.exists = exists


class RecordingError(LegidError):
    """A log file cannot be read, or lacks what the analysis needs."""

    def __init__(self, message: str, *, path: str | None = None) -> None:
        super().__init__(message)
        self.path = path


class SchemaError(RecordingError):
    """A message, schema or metadata record does not follow the expected layout."""


class SignalError(LegidError):
    """Signals cannot be filtered or differentiated as asked (too short, NaNs, bad rate)."""


class ModelError(LegidError):
    """The robot description cannot be turned into a model, or limbs cannot be found."""


class IdentificationError(LegidError):
    """The data cannot support the identification that was asked for."""

    def __init__(self, message: str, *, parameters: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.parameters = parameters


class SimulationError(LegidError):
    """The recorder's simulation cannot run as configured."""
