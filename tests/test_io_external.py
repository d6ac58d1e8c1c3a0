"""Real files from other projects (``shared/external``): conformance, rosbag2, ROS 1."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from ruamel.yaml import YAML  # a rosbags dependency

from legid.errors import RecordingError, SchemaError
from legid.io import TopicMap, iter_raw_messages, list_topics, read_recording

EXTERNAL = Path(__file__).resolve().parents[2] / "shared" / "external"
CONFORMANCE = EXTERNAL / "mcap-conformance"
ROSBAG2 = EXTERNAL / "rosbag2-resources"
ROS1 = EXTERNAL / "ros1-imu-bags"

G = 9.80665  # [m/s²] standard gravity
G_TOLERANCE = 0.15  # [m/s²] consumer IMU bias and local gravity (9.78-9.83) on a mean at rest


def _need(folder: Path) -> None:
    if not folder.is_dir():
        pytest.skip(f"{folder} absent (external test material)")


def _conformance_files() -> list[Path]:
    return sorted((CONFORMANCE / "conformance_mcap").glob("*/*.mcap"))


@pytest.mark.parametrize("path", _conformance_files() or [None], ids=lambda p: p and p.stem)
def test_conformance_messages(path: Path | None) -> None:
    _need(CONFORMANCE)
    assert path is not None
    spec = json.loads(
        (CONFORMANCE / "conformance_json" / path.parent.name / f"{path.stem}.json").read_text()
    )
    expected = [
        (
            int(f["channel_id"]),
            int(f["sequence"]),
            int(f["log_time"]),
            int(f["publish_time"]),
            bytes(int(b) for b in f["data"]),
        )
        for f in (dict(r["fields"]) for r in spec["records"] if r["type"] == "Message")
    ]
    assert list(iter_raw_messages(path)) == expected


def _rosbag2_folders() -> list[Path]:
    return sorted(p.parent for p in ROSBAG2.glob("**/metadata.yaml"))


@pytest.mark.parametrize("folder", _rosbag2_folders() or [None], ids=lambda p: p and p.name)
def test_rosbag2_folders_match_their_metadata(folder: Path | None) -> None:
    """Per-topic counts equal what rosbag2 wrote in metadata.yaml (split bags merged)."""
    _need(ROSBAG2)
    assert folder is not None
    info = YAML(typ="safe").load((folder / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    expected = {
        t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
    }
    got = {topic: n for topic, (_, n) in list_topics(folder).items()}
    assert {t: got.get(t, 0) for t in expected} == expected
    # Not a legid log: reading it as one fails with a clear line naming what is there.
    with pytest.raises(RecordingError, match="/joint_states missing or empty; topics present"):
        read_recording(folder)


def _rosbag2_files() -> list[Path]:
    return sorted(ROSBAG2.glob("**/*.mcap"))


@pytest.mark.parametrize("path", _rosbag2_files() or [None], ids=lambda p: p and p.stem)
def test_rosbag2_files_read_or_fail_clearly(path: Path | None) -> None:
    _need(ROSBAG2)
    assert path is not None
    topics = list_topics(path)
    assert topics  # every one of these files has channels
    for topic, (msgtype, _) in topics.items():
        # Asking for any of their topics as the IMU: a clear SchemaError, never a traceback.
        with pytest.raises(SchemaError, match=r"expected 'sensor_msgs/msg/Imu'|cannot be decoded"):
            read_recording(path, topics=TopicMap(joints=(), imu=topic))
        del msgtype
        break


def test_wrong_message_encoding_is_named() -> None:
    _need(ROSBAG2)
    path = next(ROSBAG2.glob("**/wrong_rmw_test_0.mcap"))
    with pytest.raises(SchemaError, match="message encoding 'wrong_format'"):
        read_recording(path, topics=TopicMap(joints=("/test_topic",)))


@pytest.mark.parametrize(
    ("name", "count", "up_axis"),
    [("test1.bag", 11865, 1), ("test2.bag", 3061, 2)],  # Husky: gravity along +y; Jackal: +z
)
def test_ros1_imu_bags(name: str, count: int, up_axis: int) -> None:
    _need(ROS1)
    path = ROS1 / name
    with pytest.raises(RecordingError, match=r"/joint_states missing.*/imu/data"):
        read_recording(path)
    rec = read_recording(path, topics=TopicMap(joints=(), imu="/imu/data"))
    assert rec.imu is not None and len(rec.imu.t_ns) == count
    assert np.all(np.diff(rec.imu.t_ns) > 0)
    mean = rec.imu.linear_acceleration.mean(axis=0)
    # Specific force at (mostly) rest: +g along the up axis of the IMU frame.
    assert abs(mean[up_axis] - G) < G_TOLERANCE
    assert rec.imu.orientation_xyzw is not None
    assert np.allclose(np.linalg.norm(rec.imu.orientation_xyzw, axis=1), 1.0, atol=1e-3)


def test_valid_files_read_without_a_warning() -> None:
    """No conformance or rosbag2 file is taken for damaged: the damage handling of
    ``legid.io.mcap_reader`` says nothing on an intact file."""
    from legid.io.mcap_reader import open_mcap

    _need(EXTERNAL)
    files = _conformance_files() + _rosbag2_files()
    assert len(files) > 200
    for path in files:
        source = open_mcap(path)
        for _ in source.batches:
            pass
        assert source.warnings == [], path
