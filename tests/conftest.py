"""Shared test fixtures: recordings made once per test run, and the ``slow`` marker.

Many modules need the same few simulated logs. :func:`recorded` makes each distinct
``ScenarioConfig`` once per run, in a folder every pytest-xdist worker shares (a file lock
keeps two workers from recording the same log twice), so the suite simulates each log once.

``pytest -m "not slow"`` skips the tests that take more than ~10 s on their own, for a quick
inner loop; ``make test`` runs everything.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # two test workers on two cores: no BLAS threads

import pytest  # noqa: E402
from filelock import FileLock  # noqa: E402

from recorder.scenarios import ScenarioConfig, record  # noqa: E402

Recorder = Callable[[ScenarioConfig], Path]


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "slow: takes more than ~10 s on its own (deselect with -m 'not slow')")


@pytest.fixture(scope="session")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recorder:
    """``recorded(config)`` -> the path of that recording, made once per test run."""
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # shared by the workers of this run
    folder = base / "recordings"
    folder.mkdir(parents=True, exist_ok=True)

    def make(config: ScenarioConfig) -> Path:
        key = hashlib.sha256(repr(config).encode()).hexdigest()[:16]
        path = folder / f"{config.scenario}_{config.profile}_{key}.mcap"
        with FileLock(str(path) + ".lock"):
            if not path.exists():
                record(config, path)
        return path

    return make


#: The short ideal hang most diagnostics, prediction and report tests read.
SHORT_HANG = ScenarioConfig(scenario="hang", duration_s=1.0, seed=3)
#: A realistic hang long enough for three 4096-sample blocks (streaming, encoder errors).
REALISTIC_HANG_12S = ScenarioConfig(scenario="hang", profile="realistic", duration_s=12.0, seed=7)
#: The shipped recording's configuration (``make record-shipped``).
IDEAL_HANG_4S = ScenarioConfig(scenario="hang", profile="ideal", duration_s=4.0)
#: An ideal trot with true contact wrenches.
IDEAL_TROT_3S = ScenarioConfig(scenario="trot", profile="ideal", duration_s=3.0)


@pytest.fixture(scope="session")
def short_hang(recorded: Recorder) -> Path:
    """A 1 s ideal hang of paper16."""
    return recorded(SHORT_HANG)


@pytest.fixture(scope="session")
def realistic_hang(recorded: Recorder) -> Path:
    """A 12 s realistic hang of paper16."""
    return recorded(REALISTIC_HANG_12S)


@pytest.fixture(scope="session")
def ideal_trot(recorded: Recorder) -> Path:
    """A 3 s ideal trot of paper16."""
    return recorded(IDEAL_TROT_3S)
