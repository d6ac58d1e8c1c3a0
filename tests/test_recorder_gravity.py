"""One gravity constant: the recorder simulates with the analyzer's ``STANDARD_GRAVITY``.

The fixed-body path of the analyzer (a log without IMU, ``use_imu=False``) models gravity with
``legid.schema.STANDARD_GRAVITY``; with a different constant in the simulator an ideal hang puts
13 of 32 base parameters 3–12σ off (issue 19 item 6). The expected values are the truth the
simulator wrote into the log.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from legid.cli import run
from legid.schema import STANDARD_GRAVITY
from recorder import sim
from recorder.scenarios import ScenarioConfig, record


def test_the_simulator_uses_the_analyzers_gravity() -> None:
    assert sim.GRAVITY == STANDARD_GRAVITY


@pytest.fixture(scope="module")
def ideal_hang(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("gravity") / "hang.mcap"
    record(ScenarioConfig(scenario="hang", profile="ideal", seed=1, duration_s=4.0), out)
    return out


def test_an_ideal_hang_analyzed_as_a_fixed_body_recovers_every_base_parameter(
    ideal_hang: Path, tmp_path: Path
) -> None:
    out = tmp_path / "fixed.json"
    code = run([str(ideal_hang), "--no-imu", "--methods", "direct", "--json", str(out),
                "--no-rrd", "--quiet"])
    assert code == 0
    document = json.loads(out.read_text())
    assert len(document["limbs"]) == 4
    for name, limb in document["limbs"].items():
        parameters = limb["base_parameters"]
        assert len(parameters) == 32, name  # Table I with the body fixed
        truth = np.array([p["true"] for p in parameters])
        estimate = np.array(limb["methods"]["direct"]["estimates"])
        tolerance = np.maximum(0.01 * np.abs(truth), 1e-3)
        error = np.abs(estimate - truth)
        worst = int(np.argmax(error / tolerance))
        # measured: worst 0.015 of the tolerance; 1.13 with the simulator at 9.81 m/s²
        assert np.all(error <= tolerance), (name, parameters[worst]["name"], error[worst])
