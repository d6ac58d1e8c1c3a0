"""Where the robot descriptions of installed packages live (for tests on more than one robot)."""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import pytest


def example_robot_data(relative: str) -> Path:
    """A file below example-robot-data's ``robots`` folder (the pip package puts it under
    ``site-packages/cmeel.prefix/share/example-robot-data/robots``); skips when absent."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    path = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))) / relative
    if not path.exists():
        pytest.skip(f"{path} not found in the example-robot-data install")
    return path
