"""Issue 15 item 1: no unstable or chattering simulation is ever written with exit 0.

Light robots (example-robot-data's 2.5 kg solo12 quadruped and bolt biped) record a hang with
the default options: no chattering, and the analysis recovers the simulator's truth (the
expected values are the truth the recorder wrote into the log). A deliberately unstable
setting stops with a one-line error, exit 1 and no file. Bad numbers are usage errors.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from robot_files import example_robot_data

from legid.cli import run as analyze
from legid.io import read_recording
from recorder.cli import main as record_cli

ROBOTS = ["solo_description/robots/solo12.urdf", "bolt_description/robots/bolt.urdf"]


def _record(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, list[str]]:
    code = record_cli([*args, "--quiet"])
    return code, capsys.readouterr().err.strip().splitlines()


@pytest.mark.slow
@pytest.mark.parametrize("robot", ROBOTS)
def test_a_light_robot_hangs_without_chattering_and_its_physics_closes(
    robot: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from test_recorder_physics import CLOSURE_TOL, closure_error

    urdf = example_robot_data(robot)
    out = tmp_path / "hang.mcap"
    code, err = _record(capsys, "--urdf", str(urdf), "--out", str(out))
    assert code == 0, err
    recording = read_recording(out)
    dq = recording.joints.velocity
    assert dq is not None and recording.truth is not None
    flips = np.mean(np.sign(dq[1:]) * np.sign(dq[:-1]) < 0, axis=0)
    assert np.all(flips < 0.01), flips  # chattering flipped 99.8 % of consecutive steps
    # An independent rigid-body check (pinocchio) of the logged torques: 1.65 N·m median when
    # the simulation chattered.
    logged = SimpleNamespace(urdf=recording.urdf, imu=recording.imu, joints=recording.joints,
                             parameters=recording.truth)
    errors = closure_error(logged)  # type: ignore[arg-type]
    assert np.median(errors) < CLOSURE_TOL and np.quantile(errors, 0.99) < CLOSURE_TOL
    result = tmp_path / "hang.json"
    assert analyze([str(out), "--methods", "direct", "--json", str(result), "--no-rrd",
                    "--quiet"]) == 0
    document = json.loads(result.read_text())
    counts = {len(limb["base_parameters"]) for limb in document["limbs"].values()}
    assert len(counts) == 1  # every limb of a symmetric robot has the same base parameters


@pytest.mark.slow
def test_solo12_hang_identifies_every_base_parameter(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "hang.mcap"
    assert _record(capsys, "--urdf", str(example_robot_data(ROBOTS[0])), "--out", str(out))[0] == 0
    result = tmp_path / "hang.json"
    assert analyze([str(out), "--methods", "direct", "--json", str(result), "--no-rrd",
                    "--quiet"]) == 0
    for name, limb in json.loads(result.read_text())["limbs"].items():
        truth = np.array([p["true"] for p in limb["base_parameters"]])
        error = np.abs(np.array(limb["methods"]["direct"]["estimates"]) - truth)
        tolerance = np.maximum(0.01 * np.abs(truth), 1e-3)
        # measured: worst 0.67 of the tolerance (HL; before: 17 and 23 base parameters per
        # leg, held-out errors of 11 %–1e9 %)
        assert np.all(error <= tolerance), (name, np.max(error / tolerance))


@pytest.mark.parametrize(
    "options",
    [
        ("--fv", "1.5", "--substeps", "1"),  # explicit damper too stiff for the step
        ("--coulomb", "explicit", "--fc", "1"),  # explicit Coulomb kicks 1.8 rad/s per step
    ],
)
def test_an_unstable_setting_stops_with_one_line_and_no_file(
    options: tuple[str, ...], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = example_robot_data(ROBOTS[0])
    out = tmp_path / "bad.mcap"
    code, err = _record(capsys, "--urdf", str(urdf), "--duration", "1", *options,
                        "--out", str(out))
    assert code == 1
    assert len(err) == 1 and "the simulation is unstable" in err[0], err
    assert "--fv/--fc" in err[0]
    assert list(tmp_path.iterdir()) == []


def test_friction_too_strong_for_any_sub_step_is_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = example_robot_data(ROBOTS[0])
    code, err = _record(capsys, "--urdf", str(urdf), "--fv", "10", "--out",
                        str(tmp_path / "x.mcap"))
    assert code == 2 and len(err) == 1 and "too strong" in err[0], err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("flag", "value"),
    [("--fv", "nan"), ("--fc", "-1"), ("--fv", "inf"), ("--fo", "nan"), ("--duration", "nan"),
     ("--duration", "inf"), ("--joint-rate", "nan"), ("--substeps", "-1")],
)
def test_non_finite_or_negative_numbers_are_usage_errors(
    flag: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, err = _record(capsys, flag, value, "--out", str(tmp_path / "x.mcap"))
    assert code == 2 and len(err) == 1 and flag in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_a_recording_the_disk_cannot_hold_is_refused_before_the_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, err = _record(capsys, "--duration", "1e12", "--out", str(tmp_path / "x.mcap"))
    assert code == 2 and len(err) == 1 and "GB" in err[0] and "--duration" in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_a_long_recording_notes_its_estimated_size(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from recorder.cli import _check_size
    from recorder.scenarios import ScenarioConfig

    _check_size(ScenarioConfig(duration_s=3600.0, profile="realistic"), tmp_path / "x.mcap")
    note = capsys.readouterr().err
    # 33 bytes per joint sample (paper16's shipped realistic recording): 16 joints at 1 kHz
    assert "about 1.9 GB" in note and "0.53 MB per second" in note, note


def test_sigterm_leaves_no_file(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "long.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "recorder.cli", "--duration", "600",
                             "--out", str(out), "--quiet"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not any(tmp_path.iterdir()) and time.monotonic() < deadline:  # the temporary file
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "terminated" in err
    assert list(tmp_path.iterdir()) == []
