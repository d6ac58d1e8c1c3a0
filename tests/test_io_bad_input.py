"""Damaged and unusable input: one clear legid error, or a warning with exactly-correct data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_io import JS, joint_msg, write_log

from legid.errors import LegidError, RecordingError, SchemaError
from legid.io import read_recording
from legid.recording import ImuSamples, JointSamples, Recording
from recorder.mcap_writer import write_mcap

N = 3000  # one zstd chunk; the flips hit chunk, index and summary bytes
MS = 1_000_000


@pytest.fixture(scope="module")
def good_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, JointSamples]:
    rng = np.random.default_rng(7)
    t = 10**9 + np.arange(N, dtype=np.int64) * MS
    joints = JointSamples(t, ("A", "B"), rng.normal(size=(N, 2)), rng.normal(size=(N, 2)), None)
    imu = ImuSamples(t, "imu", None, rng.normal(size=(N, 3)), rng.normal(size=(N, 3)))
    path = tmp_path_factory.mktemp("bad") / "good.mcap"
    write_mcap(path, joints=joints, imu=imu, urdf="<robot/>", metadata={"k": "v"})
    return path, joints


def _matches_truth(rec: Recording, truth: JointSamples) -> None:
    """Every sample returned is a true sample (stamp and values): nothing silently wrong."""
    index = np.searchsorted(truth.t_ns, rec.joints.t_ns)
    assert np.all(index < len(truth.t_ns))
    assert np.array_equal(truth.t_ns[index], rec.joints.t_ns)
    assert np.array_equal(truth.position[index], rec.joints.position)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="does not exist"):
        read_recording(tmp_path / "nope.mcap")


def test_empty_file(tmp_path: Path) -> None:
    (tmp_path / "e.mcap").write_bytes(b"")
    with pytest.raises(RecordingError, match="is empty"):
        read_recording(tmp_path / "e.mcap")


def test_not_an_mcap(tmp_path: Path) -> None:
    (tmp_path / "x.mcap").write_text("time,q\n0,1\n")
    with pytest.raises(RecordingError, match="neither an MCAP file nor a ROS bag"):
        read_recording(tmp_path / "x.mcap")


def test_truncated_keeps_the_intact_prefix(
    good_log: tuple[Path, JointSamples], tmp_path: Path
) -> None:
    path, truth = good_log
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    # Cut inside the summary: every chunk intact, the metadata lost.
    cut.write_bytes(data[: len(data) - 200])
    rec = read_recording(cut)
    assert any("truncated" in w for w in rec.warnings)
    _matches_truth(rec, truth)
    # Cut inside the (single) data chunk: nothing of /joint_states is left.
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(RecordingError, match="/joint_states missing"):
        read_recording(cut)


def test_flipped_bits_never_give_wrong_samples(
    good_log: tuple[Path, JointSamples], tmp_path: Path
) -> None:
    path, truth = good_log
    data = bytearray(path.read_bytes())
    rng = np.random.default_rng(3)
    positions = np.unique(np.concatenate([rng.integers(8, len(data) - 8, 40), [9, 30, 60]]))
    outcomes = {"error": 0, "read": 0}
    for pos in positions.tolist():
        damaged = bytearray(data)
        damaged[pos] ^= 1 << int(rng.integers(0, 8))
        f = tmp_path / "flip.mcap"
        f.write_bytes(bytes(damaged))
        try:
            rec = read_recording(f)
        except LegidError as err:
            assert "\n" not in str(err)
            outcomes["error"] += 1
            continue
        _matches_truth(rec, truth)
        outcomes["read"] += 1
    assert outcomes["error"] > 0  # a flip inside the zstd chunk is caught (CRC / zstd)


def test_unknown_message_encoding(tmp_path: Path) -> None:
    write_log(
        tmp_path / "enc.mcap",
        [("/joint_states", JS, 1, joint_msg(1, ["A"], [0]))],
        encoding="protobuf",
    )
    with pytest.raises(SchemaError, match="message encoding 'protobuf'"):
        read_recording(tmp_path / "enc.mcap")


def test_required_topic_missing_lists_the_topics(tmp_path: Path) -> None:
    write_log(tmp_path / "m.mcap", [("/js", JS, 1, joint_msg(1, ["A"], [0]))])
    with pytest.raises(RecordingError, match=r"/joint_states missing .* /js \(sensor_msgs/msg/Joi"):
        read_recording(tmp_path / "m.mcap")


def test_joint_names_not_in_the_log(good_log: tuple[Path, JointSamples]) -> None:
    with pytest.raises(RecordingError, match=r"joints \['LF_HAA'\] are not in the log; it has"):
        read_recording(good_log[0], joint_names=["A", "LF_HAA"])


def test_a_few_nans_are_dropped_with_a_warning(tmp_path: Path) -> None:
    q = np.arange(100.0)
    q[[10, 50]] = np.nan
    msgs = [
        ("/joint_states", JS, k * MS + 1, joint_msg(k * MS + 1, ["A"], [q[k]], [1.0]))
        for k in range(100)
    ]
    write_log(tmp_path / "n.mcap", msgs)
    rec = read_recording(tmp_path / "n.mcap")
    assert len(rec.joints.t_ns) == 98 and np.isfinite(rec.joints.position).all()
    assert any("2 of 100 samples hold NaN" in w for w in rec.warnings)


def test_many_nans_are_refused(tmp_path: Path) -> None:
    msgs = [
        ("/joint_states", JS, k * MS + 1, joint_msg(k * MS + 1, ["A"], [np.nan if k % 2 else k]))
        for k in range(100)
    ]
    write_log(tmp_path / "n.mcap", msgs)
    with pytest.raises(RecordingError, match="50 of 100 samples hold NaN"):
        read_recording(tmp_path / "n.mcap")


def test_all_nan_effort_is_absent(tmp_path: Path) -> None:
    msgs = [
        ("/joint_states", JS, k * MS + 1, joint_msg(k * MS + 1, ["A"], [k], [], [np.nan]))
        for k in range(10)
    ]
    write_log(tmp_path / "n.mcap", msgs)
    rec = read_recording(tmp_path / "n.mcap")
    assert rec.joints.effort is None and len(rec.joints.t_ns) == 10


def test_repeated_stamps_are_refused(tmp_path: Path) -> None:
    msgs = [("/joint_states", JS, k, joint_msg(5 * MS, ["A"], [k])) for k in range(1, 4)]
    msgs.append(("/joint_states", JS, 9, joint_msg(6 * MS, ["A"], [9])))
    write_log(tmp_path / "d.mcap", msgs)
    with pytest.raises(RecordingError, match="2 repeated stamps"):
        read_recording(tmp_path / "d.mcap")
