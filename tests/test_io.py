"""legid.io.read_recording: round trips and logs written independently with rosbags' serializer."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer
from rosbags.typesys import Stores, get_typestore

from legid import schema
from legid.errors import RecordingError, SchemaError, UsageError
from legid.io import TopicMap, list_topics, read_recording
from legid.recording import ImuSamples, JointSamples, PoseSamples, WrenchSamples
from recorder.mcap_writer import write_mcap

TS = get_typestore(Stores.ROS2_HUMBLE)
T = TS.types
MS = 1_000_000


def _header(t: int, frame: str = "") -> object:
    stamp = T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)


def joint_msg(
    t: int, names: list[str], q: Iterable[float], v: Iterable[float] = (), e: Iterable[float] = ()
) -> object:
    return T["sensor_msgs/msg/JointState"](
        header=_header(t),
        name=names,
        position=np.asarray(list(q), float),
        velocity=np.asarray(list(v), float),
        effort=np.asarray(list(e), float),
    )


def imu_msg(t: int, w: Iterable[float], a: Iterable[float]) -> object:
    V = T["geometry_msgs/msg/Vector3"]
    return T["sensor_msgs/msg/Imu"](
        header=_header(t, "imu"),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0, y=0, z=0, w=1),
        orientation_covariance=np.zeros(9),
        angular_velocity=V(*w),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=V(*a),
        linear_acceleration_covariance=np.zeros(9),
    )


def write_log(
    path: Path, messages: list[tuple[str, str, int, object]], *, encoding: str = "cdr"
) -> None:
    """An MCAP written with mcap + rosbags only (independent of recorder.mcap_writer)."""
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        ids: dict[str, int] = {}
        for topic, msgtype, t, msg in messages:
            if topic not in ids:
                text, _ = TS.generate_msgdef(msgtype, ros_version=2)
                sid = w.register_schema(name=msgtype, encoding="ros2msg", data=text.encode())
                ids[topic] = w.register_channel(
                    topic=topic, message_encoding=encoding, schema_id=sid
                )
            w.add_message(
                ids[topic], log_time=t, publish_time=t, data=bytes(TS.serialize_cdr(msg, msgtype))
            )
        w.finish()


JS, IMU = schema.JOINT_STATE_TYPE, schema.IMU_TYPE


def test_round_trip_of_the_writer(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    n = 300
    t = 5 * 10**9 + np.arange(n, dtype=np.int64) * MS
    joints = JointSamples(t, ("A", "B", "C"), *(rng.normal(size=(n, 3)) for _ in range(3)))
    imu = ImuSamples(
        t[::2] + 3,
        "imu_link",
        rng.normal(size=(n // 2, 4)),
        rng.normal(size=(n // 2, 3)),
        rng.normal(size=(n // 2, 3)),
    )
    contact = WrenchSamples(t[:10], "LF_FOOT", rng.normal(size=(10, 3)), rng.normal(size=(10, 3)))
    commanded = JointSamples(t, ("A", "B", "C"), np.zeros((n, 3)), None, rng.normal(size=(n, 3)))
    pose = PoseSamples(t, "world", "base", rng.normal(size=(n, 3)), rng.normal(size=(n, 4)))
    path = tmp_path / "log.mcap"
    write_mcap(
        path,
        joints=joints,
        imu=imu,
        urdf="<robot/>",
        metadata={schema.META_BASE_LINK: "base"},
        truth={schema.TRUTH_PARAMETERS: json.dumps({"L.m": 2.5, "J.fv": 1})},
        contacts={"LF": contact},
        commanded=commanded,
        base_pose=pose,
    )
    rec = read_recording(path)
    assert rec.warnings == ()
    assert rec.joints.names == ("A", "B", "C")
    for got, want in ((rec.joints, joints), (rec.commanded, commanded)):
        assert got is not None
        assert np.array_equal(got.t_ns, want.t_ns)
        for field in ("position", "velocity", "effort"):
            a, b = getattr(got, field), getattr(want, field)
            assert (a is None and b is None) or np.array_equal(a, b)
    assert rec.imu is not None and rec.imu.frame_id == "imu_link"
    assert np.array_equal(rec.imu.t_ns, imu.t_ns)
    assert np.array_equal(rec.imu.orientation_xyzw, imu.orientation_xyzw)
    assert np.array_equal(rec.imu.angular_velocity, imu.angular_velocity)
    assert np.array_equal(rec.imu.linear_acceleration, imu.linear_acceleration)
    assert np.array_equal(rec.contacts["LF"].force, contact.force)
    assert rec.contacts["LF"].frame_id == "LF_FOOT"
    assert rec.base_pose is not None and np.array_equal(
        rec.base_pose.rotation_xyzw, pose.rotation_xyzw
    )
    assert rec.urdf == "<robot/>"
    assert rec.truth == {"L.m": 2.5, "J.fv": 1.0}
    assert list_topics(path)[schema.JOINT_STATES_TOPIC] == (JS, n)


def test_imu_without_orientation_reads_none(tmp_path: Path) -> None:
    t = np.arange(5, dtype=np.int64) * MS + 1
    joints = JointSamples(t, ("A",), np.zeros((5, 1)), None, None)
    imu = ImuSamples(t, "imu", None, np.ones((5, 3)), np.ones((5, 3)))
    write_mcap(tmp_path / "a.mcap", joints=joints, imu=imu, urdf="", metadata={})
    rec = read_recording(tmp_path / "a.mcap")
    assert rec.imu is not None and rec.imu.orientation_xyzw is None
    assert rec.joints.velocity is None and rec.joints.effort is None


def test_joints_spread_over_topics_in_any_order(tmp_path: Path) -> None:
    """Two topics, names in another order, same clock: merged by name, values exact."""
    msgs = []
    for k in range(20):
        t = 10**9 + k * MS
        msgs.append(("/legs/front", JS, t, joint_msg(t, ["F2", "F1"], [k + 0.2, k + 0.1])))
        msgs.append(("/legs/hind", JS, t, joint_msg(t, ["H1"], [k + 0.3])))
    path = tmp_path / "split.mcap"
    write_log(path, msgs)
    topics = TopicMap.from_pairs(["joints=/legs/front,/legs/hind"])
    rec = read_recording(path, topics=topics, joint_names=["F1", "F2", "H1"])
    k = np.arange(20.0)[:, None]
    assert np.array_equal(rec.joints.position, k + np.array([0.1, 0.2, 0.3]))
    assert rec.joints.velocity is None
    assert rec.warnings == ()


def test_names_changing_mid_stream_use_the_per_message_path(tmp_path: Path) -> None:
    """The second half publishes a longer name: rows stay correct per name set."""
    msgs = [("/joint_states", JS, k * MS + 1, joint_msg(k * MS + 1, ["A"], [k])) for k in range(10)]
    msgs += [
        ("/joint_states", JS, k * MS + 1, joint_msg(k * MS + 1, ["B_long"], [-k]))
        for k in range(10)
    ]
    path = tmp_path / "names.mcap"
    write_log(path, msgs)
    rec = read_recording(path, joint_names=["B_long", "A"])
    assert np.array_equal(rec.joints.position, np.column_stack([-np.arange(10), np.arange(10)]))


def test_out_of_order_stamps_sorted_with_a_warning(tmp_path: Path) -> None:
    order = [0, 1, 3, 2, 4, 5]
    msgs = [("/joint_states", JS, 100 + k, joint_msg(k * MS + 1, ["A"], [k])) for k in order]
    write_log(tmp_path / "o.mcap", msgs)
    rec = read_recording(tmp_path / "o.mcap")
    assert np.array_equal(rec.joints.position[:, 0], np.arange(6))
    assert any("backwards" in w for w in rec.warnings)


def test_gaps_reported(tmp_path: Path) -> None:
    ks = [k for k in range(100) if not 40 <= k < 45]  # 5 messages dropped
    msgs = [("/joint_states", JS, k * MS + 1, joint_msg(k * MS + 1, ["A"], [k])) for k in ks]
    write_log(tmp_path / "g.mcap", msgs)
    rec = read_recording(tmp_path / "g.mcap")
    assert any("1 gaps (about 5 messages missing" in w for w in rec.warnings), rec.warnings


def test_unstamped_publisher_falls_back_to_log_time(tmp_path: Path) -> None:
    msgs = [("/joint_states", JS, (k + 1) * MS, joint_msg(0, ["A"], [k])) for k in range(5)]
    write_log(tmp_path / "u.mcap", msgs)
    rec = read_recording(tmp_path / "u.mcap")
    assert np.array_equal(rec.joints.t_ns, (np.arange(5) + 1) * MS)
    assert any("all zero" in w for w in rec.warnings)


def test_imu_keeps_its_own_clock(tmp_path: Path) -> None:
    msgs = [("/joint_states", JS, k * MS + 1, joint_msg(k * MS + 1, ["A"], [k])) for k in range(10)]
    msgs += [
        ("/imu/data", IMU, k * 2_500_000 + 7, imu_msg(k * 2_500_000 + 7, (k, 0, 0), (0, 0, 9.81)))
        for k in range(4)
    ]
    msgs.sort(key=lambda m: m[2])
    write_log(tmp_path / "i.mcap", msgs)
    rec = read_recording(tmp_path / "i.mcap")
    assert rec.imu is not None
    assert np.array_equal(rec.imu.t_ns, np.arange(4) * 2_500_000 + 7)
    assert np.array_equal(rec.imu.angular_velocity[:, 0], np.arange(4.0))


def test_topic_map_from_file_and_pairs(tmp_path: Path) -> None:
    f = tmp_path / "topics.toml"
    f.write_text('[topics]\nimu = "/my/imu"\njoints = ["/a", "/b"]\n')
    m = TopicMap.from_file(f)
    assert m.imu == "/my/imu" and m.joints == ("/a", "/b")
    assert set(m.required()) == {"/a", "/b", "/my/imu"}
    assert TopicMap.from_pairs(["tf=/odom_tf"]).tf == "/odom_tf"
    with pytest.raises(UsageError, match="unknown topic key 'gyro'"):
        TopicMap.from_pairs(["gyro=/x"])
    with pytest.raises(UsageError, match="expected KEY=/topic"):
        TopicMap.from_pairs(["imu"])


def test_remapped_topic_that_is_absent_is_refused(tmp_path: Path) -> None:
    msgs = [("/joint_states", JS, 1, joint_msg(1, ["A"], [0]))]
    write_log(tmp_path / "r.mcap", msgs)
    with pytest.raises(RecordingError, match=r"/my/imu missing .*topics present: /joint_states"):
        read_recording(tmp_path / "r.mcap", topics=TopicMap(imu="/my/imu"))


def test_wrong_type_on_a_topic_is_a_schema_error(tmp_path: Path) -> None:
    msgs = [("/joint_states", IMU, 1, imu_msg(1, (0, 0, 0), (0, 0, 0)))]
    write_log(tmp_path / "t.mcap", msgs)
    with pytest.raises(SchemaError, match="has type 'sensor_msgs/msg/Imu'"):
        read_recording(tmp_path / "t.mcap")


def _bag_messages() -> list[tuple[str, int, object]]:
    out: list[tuple[str, int, object]] = []
    for k in range(30):
        t = 2 * 10**9 + k * MS
        out.append((JS, t, joint_msg(t, ["A", "B"], [k, -k], [0.5 * k, 1.0], [k + 0.25, 2.0])))
        out.append((IMU, t + 1, imu_msg(t + 1, (k, 0.0, 0.0), (0.0, 0.0, 9.81))))
    return out


def _check_bag(rec: object) -> None:
    from legid.recording import Recording

    assert isinstance(rec, Recording)
    k = np.arange(30.0)
    assert rec.joints.names == ("A", "B")
    assert np.array_equal(rec.joints.position, np.column_stack([k, -k]))
    assert rec.joints.effort is not None
    assert np.array_equal(rec.joints.effort[:, 0], k + 0.25)
    assert rec.imu is not None
    assert np.array_equal(rec.imu.t_ns, 2 * 10**9 + np.arange(30) * MS + 1)
    assert np.array_equal(rec.imu.angular_velocity[:, 0], k)


def test_rosbag2_sqlite3_folder(tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2

    folder = tmp_path / "bag"
    with Writer2(folder, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conns = {
            JS: writer.add_connection("/joint_states", JS, typestore=TS),
            IMU: writer.add_connection("/imu/data", IMU, typestore=TS),
        }
        for msgtype, t, msg in _bag_messages():
            writer.write(conns[msgtype], t, bytes(TS.serialize_cdr(msg, msgtype)))
    assert any(folder.glob("*.db3"))
    _check_bag(read_recording(folder))


def test_ros1_bag(tmp_path: Path) -> None:
    from rosbags.rosbag1 import Writer as Writer1

    ts1 = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "log.bag"
    with Writer1(path) as writer:
        conns = {
            JS: writer.add_connection("/joint_states", JS, typestore=ts1),
            IMU: writer.add_connection("/imu/data", IMU, typestore=ts1),
        }
        for msgtype, t, msg in _bag_messages():
            writer.write(conns[msgtype], t, ts1.serialize_ros1(_to_ros1(ts1, msg), msgtype))
    _check_bag(read_recording(path))


def _to_ros1(ts1: object, msg: object) -> object:
    """The same message built from the ROS 1 typestore (its Header has a ``seq``)."""
    import dataclasses

    types = ts1.types  # type: ignore[attr-defined]
    cls = types[msg.__msgtype__]  # type: ignore[attr-defined]
    values = {}
    for f in dataclasses.fields(cls):
        if f.name == "seq":
            values["seq"] = 0
            continue
        v = getattr(msg, f.name)
        values[f.name] = _to_ros1(ts1, v) if hasattr(v, "__msgtype__") else v
    return cls(**values)
