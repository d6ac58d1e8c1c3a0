"""legid-record: exit codes, one-line errors, no overwrite, readable and reproducible files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from legid import schema
from recorder.cli import main

SHORT = ["--duration", "0.2", "--quiet"]


def _record(out: Path, *extra: str) -> int:
    return main(["--out", str(out), *SHORT, *extra])


def test_bad_option_is_one_line_and_exit_2() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "recorder.cli", "--scenario", "fly", "--out", "x.mcap"],
        capture_output=True, text=True, check=False,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "fly" in lines[0] and "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "args",
    [["--imu-rate", "300"], ["--duration", "-1"], ["--excitation", "sinusoids"],
     ["--urdf", "/nonexistent.urdf"], ["--sinusoids", "HAA=1,2", "--excitation", "sinusoids"]],
)
def test_inconsistent_options_exit_2(tmp_path: Path, args: list[str],
                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert _record(tmp_path / "x.mcap", *args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("legid-record: error:")
    assert not (tmp_path / "x.mcap").exists()


def test_existing_output_is_refused_without_force(tmp_path: Path) -> None:
    out = tmp_path / "a.mcap"
    out.write_bytes(b"keep me")
    assert _record(out) == 2
    assert out.read_bytes() == b"keep me"
    assert _record(out, "--force") == 0
    assert out.read_bytes() != b"keep me"


def test_same_seed_gives_identical_bytes(tmp_path: Path) -> None:
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    assert _record(a, "--profile", "realistic", "--seed", "3") == 0
    assert _record(b, "--profile", "realistic", "--seed", "3") == 0
    assert a.read_bytes() == b.read_bytes()


def test_file_reads_with_mcap_and_rosbags(tmp_path: Path) -> None:
    out = tmp_path / "shake.mcap"
    assert _record(out, "--scenario", "shake", "--profile", "realistic") == 0
    with out.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {c.topic for c in summary.channels.values()}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert {schema.JOINT_STATES_TOPIC, schema.IMU_TOPIC, schema.ROBOT_DESCRIPTION_TOPIC} <= topics
    assert metadata[schema.METADATA_NAME][schema.META_SCENARIO] == "shake"
    truth = json.loads(metadata[schema.TRUTH_METADATA_NAME][schema.TRUTH_PARAMETERS])
    assert truth["LF_FOOT.m"] == pytest.approx(5.54)

    typestore = get_typestore(Stores.ROS2_HUMBLE)
    counts: dict[str, int] = {}
    with AnyReader([out], default_typestore=typestore) as bag:
        for connection, _, raw in bag.messages():
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            msg = bag.deserialize(raw, connection.msgtype)
            if connection.topic == schema.IMU_TOPIC and counts[connection.topic] == 1:
                up = np.array([msg.linear_acceleration.x, msg.linear_acceleration.y,
                               msg.linear_acceleration.z])
                assert up[2] == pytest.approx(9.81, abs=0.5)  # at rest at t = 0, with noise
                assert msg.header.frame_id == "imu"
    assert counts[schema.JOINT_STATES_TOPIC] == 200
    assert counts[schema.IMU_TOPIC] == 200
