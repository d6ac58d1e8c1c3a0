"""legid: base-parameter identification of legged robots from ROS 2 / MCAP logs.

``legid.analyze(path, options)`` runs the whole analysis and returns a
:class:`legid.pipeline.Analysis`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from legid.errors import (
    IdentificationError,
    LegidError,
    ModelError,
    RecordingError,
    SchemaError,
    SignalError,
    UsageError,
)

if TYPE_CHECKING:
    from legid.pipeline import Analysis, AnalysisOptions, analyze

__version__ = "0.1.0"

__all__ = [
    "Analysis",
    "AnalysisOptions",
    "IdentificationError",
    "LegidError",
    "ModelError",
    "RecordingError",
    "SchemaError",
    "SignalError",
    "UsageError",
    "__version__",
    "analyze",
]


def __getattr__(name: str) -> Any:
    # The analysis stack (pinocchio, scipy) loads only when it is used, so that the recorder and
    # `legid.schema` users stay light.
    if name in {"analyze", "Analysis", "AnalysisOptions"}:
        from legid import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'legid' has no attribute {name!r}")
