"""legid: base-parameter identification of legged robots from ROS 2 / MCAP logs.

``legid.analyze(path, legid.AnalysisOptions(...))`` runs the whole analysis and returns a
:class:`legid.Analysis`; ``legid.to_document(analysis)`` is its JSON document.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from legid.errors import (
    IdentificationError,
    LegidError,
    ModelError,
    OptionError,
    OutputError,
    RecordingError,
    SchemaError,
    SignalError,
    UsageError,
)
from legid.options import AnalysisOptions

if TYPE_CHECKING:
    from legid.analysis import Analysis
    from legid.json_output import to_document
    from legid.pipeline import analyze

__version__ = "0.1.0"

__all__ = [
    "Analysis",
    "AnalysisOptions",
    "IdentificationError",
    "LegidError",
    "ModelError",
    "OptionError",
    "OutputError",
    "RecordingError",
    "SchemaError",
    "SignalError",
    "UsageError",
    "__version__",
    "analyze",
    "to_document",
]

#: Lazily loaded names -> their module: the analysis stack (pinocchio, scipy) loads only when it
#: is used, so that the recorder, the command line's --help and `legid.schema` users stay light.
_LAZY = {"analyze": "legid.pipeline", "Analysis": "legid.analysis",
         "to_document": "legid.json_output"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'legid' has no attribute {name!r}")
