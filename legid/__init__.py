"""legid: base-parameter identification of legged robots from ROS 2 / MCAP logs."""

from legid.errors import (
    IdentificationError,
    LegidError,
    ModelError,
    RecordingError,
    SchemaError,
    SignalError,
)

__version__ = "0.1.0"

__all__ = [
    "IdentificationError",
    "LegidError",
    "ModelError",
    "RecordingError",
    "SchemaError",
    "SignalError",
    "__version__",
]
