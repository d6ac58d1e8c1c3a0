"""recorder.mcap_writer: byte-exact CDR (against rosbags' serializer) and the log contract."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from legid import schema
from legid.errors import RecordingError
from legid.io import cdr
from legid.recording import ImuSamples, JointSamples, PoseSamples, WrenchSamples
from recorder.mcap_writer import write_mcap

TS = get_typestore(Stores.ROS2_HUMBLE)
T = TS.types
N = 7
STAMPS = np.array([0, 1, 999_999_999, 1_000_000_000, 1_700_000_000_123_456_789, 5, 6])


def _header(t: int, frame: str) -> object:
    stamp = T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)


def _vec(v: np.ndarray) -> object:
    return T["geometry_msgs/msg/Vector3"](x=v[0], y=v[1], z=v[2])


def _quat(q: np.ndarray) -> object:
    return T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])


def _rows(layout: cdr.FixedLayout, values: dict[str, np.ndarray]) -> list[bytes]:
    packed = layout.pack(STAMPS, values)
    return [row.tobytes() for row in packed]


@pytest.mark.parametrize("n_velocity", [3, 0])
def test_joint_state_bytes_equal_rosbags(n_velocity: int) -> None:
    rng = np.random.default_rng(1)
    names = ["a", "bc", "LF_HAA_long_name"]  # lengths 2, 3, 17 with NUL: every padding case
    pos, vel, eff = (
        rng.normal(size=(N, 3)),
        rng.normal(size=(N, n_velocity)),
        rng.normal(size=(N, 3)),
    )
    layout = cdr.joint_state_layout("frame", names, 3, n_velocity, 3)
    ours = _rows(layout, {cdr.POSITION: pos, cdr.VELOCITY: vel, cdr.EFFORT: eff})
    for i in range(N):
        msg = T["sensor_msgs/msg/JointState"](
            header=_header(int(STAMPS[i]), "frame"),
            name=names,
            position=pos[i],
            velocity=vel[i],
            effort=eff[i],
        )
        assert ours[i] == bytes(TS.serialize_cdr(msg, schema.JOINT_STATE_TYPE))


@pytest.mark.parametrize("frame", ["imu", "imu_link_x"])
def test_imu_bytes_equal_rosbags(frame: str) -> None:
    rng = np.random.default_rng(2)
    v = {
        name: rng.normal(size=(N, slot.count)) for name, slot in cdr.imu_layout(frame).slots.items()
    }
    ours = _rows(cdr.imu_layout(frame), v)
    for i in range(N):
        msg = T["sensor_msgs/msg/Imu"](
            header=_header(int(STAMPS[i]), frame),
            orientation=_quat(v[cdr.ORIENTATION][i]),
            orientation_covariance=v[cdr.ORIENTATION_COV][i],
            angular_velocity=_vec(v[cdr.ANGULAR_VELOCITY][i]),
            angular_velocity_covariance=v[cdr.ANGULAR_VELOCITY_COV][i],
            linear_acceleration=_vec(v[cdr.LINEAR_ACCELERATION][i]),
            linear_acceleration_covariance=v[cdr.LINEAR_ACCELERATION_COV][i],
        )
        assert ours[i] == bytes(TS.serialize_cdr(msg, schema.IMU_TYPE))


def test_wrench_and_tf_bytes_equal_rosbags() -> None:
    rng = np.random.default_rng(3)
    f, tq = rng.normal(size=(N, 3)), rng.normal(size=(N, 3))
    wrench = _rows(cdr.wrench_stamped_layout("LF_FOOT"), {cdr.FORCE: f, cdr.TORQUE: tq})
    p, q = rng.normal(size=(N, 3)), rng.normal(size=(N, 4))
    tf = _rows(cdr.tf_message_layout("world", "base"), {cdr.TRANSLATION: p, cdr.ROTATION: q})
    for i in range(N):
        w = T["geometry_msgs/msg/WrenchStamped"](
            header=_header(int(STAMPS[i]), "LF_FOOT"),
            wrench=T["geometry_msgs/msg/Wrench"](force=_vec(f[i]), torque=_vec(tq[i])),
        )
        assert wrench[i] == bytes(TS.serialize_cdr(w, schema.WRENCH_STAMPED_TYPE))
        transform = T["geometry_msgs/msg/TransformStamped"](
            header=_header(int(STAMPS[i]), "world"),
            child_frame_id="base",
            transform=T["geometry_msgs/msg/Transform"](
                translation=_vec(p[i]), rotation=_quat(q[i])
            ),
        )
        msg = T["tf2_msgs/msg/TFMessage"](transforms=[transform])
        assert tf[i] == bytes(TS.serialize_cdr(msg, schema.TF_MESSAGE_TYPE))


def _data(n: int = 50) -> dict[str, object]:
    rng = np.random.default_rng(4)
    t = 1_000_000_000 + np.arange(n, dtype=np.int64) * 1_000_000
    joints = JointSamples(
        t, ("J1", "J2"), rng.normal(size=(n, 2)), rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    )
    imu = ImuSamples(
        t + 500_000, "imu_link", None, rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    )
    contact = WrenchSamples(t, "LF_FOOT", rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))
    pose = PoseSamples(t, "world", "base", rng.normal(size=(n, 3)), rng.normal(size=(n, 4)))
    return dict(
        joints=joints,
        imu=imu,
        urdf="<robot name='r'/>",
        metadata={"seed": "1"},
        truth={"parameters": '{"L.m": 1.5}'},
        contacts={"LF": contact},
        base_pose=pose,
    )


def test_file_follows_the_log_contract(tmp_path: Path) -> None:
    path = tmp_path / "log.mcap"
    data = _data()
    write_mcap(path, **data)  # type: ignore[arg-type]
    with path.open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == schema.MCAP_PROFILE
        previous = -1
        topics = set()
        for sch, channel, message in reader.iter_messages(log_time_order=False):
            assert sch is not None and sch.encoding == schema.SCHEMA_ENCODING
            assert channel.message_encoding == schema.MESSAGE_ENCODING
            assert "offered_qos_profiles" in channel.metadata
            assert message.log_time == message.publish_time >= previous  # interleaved in time
            previous = message.log_time
            topics.add(channel.topic)
            if channel.topic != schema.ROBOT_DESCRIPTION_TOPIC:
                msg = TS.deserialize_cdr(message.data, sch.name)
                header = (
                    msg.transforms[0].header if channel.topic == schema.TF_TOPIC else msg.header
                )
                assert header.stamp.sec * 10**9 + header.stamp.nanosec == message.log_time
        attachments = {a.name: a.data for a in reader.iter_attachments()}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert topics == {
        schema.JOINT_STATES_TOPIC,
        schema.IMU_TOPIC,
        schema.ROBOT_DESCRIPTION_TOPIC,
        "/contacts/LF",
        schema.TF_TOPIC,
    }
    assert attachments[schema.URDF_ATTACHMENT_NAME] == b"<robot name='r'/>"
    assert metadata == {
        schema.METADATA_NAME: {"seed": "1"},
        schema.TRUTH_METADATA_NAME: {"parameters": '{"L.m": 1.5}'},
    }


def test_rosbags_anyreader_reads_the_values(tmp_path: Path) -> None:
    path = tmp_path / "log.mcap"
    data = _data()
    write_mcap(path, **data)  # type: ignore[arg-type]
    joints = data["joints"]
    assert isinstance(joints, JointSamples)
    with AnyReader([path], default_typestore=TS) as reader:
        conn = [c for c in reader.connections if c.topic == schema.JOINT_STATES_TOPIC]
        got = [
            reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conn)
        ]
        imu = [c for c in reader.connections if c.topic == schema.IMU_TOPIC]
        first_imu = next(reader.deserialize(r, c.msgtype) for c, _, r in reader.messages(imu))
    assert np.array_equal(np.array([m.position for m in got]), joints.position)
    assert np.array_equal(np.array([m.effort for m in got]), joints.effort)
    assert list(got[0].name) == ["J1", "J2"]
    assert first_imu.header.frame_id == "imu_link"
    assert first_imu.orientation_covariance[0] == -1.0  # REP 145: no orientation given


def test_refuses_an_existing_file_unless_forced(tmp_path: Path) -> None:
    path = tmp_path / "log.mcap"
    path.write_bytes(b"keep me")
    with pytest.raises(RecordingError, match="already exists"):
        write_mcap(path, **_data())  # type: ignore[arg-type]
    assert path.read_bytes() == b"keep me"
    write_mcap(path, force=True, **_data())  # type: ignore[arg-type]
    assert path.read_bytes()[:8] == b"\x89MCAP0\r\n"


def test_bad_shape_leaves_no_file(tmp_path: Path) -> None:
    data = _data()
    j = data["joints"]
    assert isinstance(j, JointSamples)
    data["joints"] = JointSamples(j.t_ns, j.names, j.position[:, :1], j.velocity, j.effort)
    with pytest.raises(RecordingError, match=r"expected shape \(50, 2\)"):
        write_mcap(tmp_path / "log.mcap", **data)  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []
