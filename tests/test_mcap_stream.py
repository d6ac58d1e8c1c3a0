"""Issue 15 item 6: the recorder writes its MCAP as it simulates, with the same bytes.

The reference is the former writer's path: whole arrays, one stamp-sorted pass through
``mcap``'s own ``Writer.add_message``. The block-by-block writer (with its bulk message path)
must give the same bytes, also when the IMU's samples straddle block boundaries. (Checked once
against a file the former in-memory writer made: the paper16 ideal hang, sha256 96b13f0e…,
before the log gained its ``imu_bias_std`` metadata.)
"""

from __future__ import annotations

from pathlib import Path

import pytest

from recorder import mcap_writer
from recorder.mcap_writer import McapStream, write_mcap
from recorder.scenarios import ScenarioConfig, record, simulate

SHIPPED = Path(__file__).resolve().parents[1] / "recordings" / "paper16_hang.mcap"
@pytest.mark.slow
def test_streamed_recording_equals_the_shipped_file_byte_for_byte(tmp_path: Path) -> None:
    # `make record-shipped` is deterministic: the same command gives the shipped bytes
    out = tmp_path / "hang.mcap"
    record(ScenarioConfig(scenario="hang", profile="ideal", seed=1, duration_s=4.0), out)
    assert out.read_bytes() == SHIPPED.read_bytes()


def test_blocks_give_the_bytes_of_one_whole_write(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # 2.5 s = 3 blocks of 1000 samples; an IMU every 3rd sample straddles the block edges;
    # realistic sensors add /commands/joint_torque and noise drawn block by block.
    config = ScenarioConfig(scenario="shake", profile="realistic", seed=4, duration_s=2.5,
                            imu_rate_hz=1000.0 / 3)
    streamed = tmp_path / "streamed.mcap"
    record(config, streamed)
    result = simulate(config)
    # the whole write goes through mcap's add_message, message by message (the former path)
    monkeypatch.setattr(mcap_writer, "_add_messages_fast", lambda *args: False)
    whole = tmp_path / "whole.mcap"
    write_mcap(whole, joints=result.joints, imu=result.imu, urdf=result.urdf,
               metadata=result.metadata, truth=result.truth, commanded=result.commanded,
               base_pose=result.base_pose)
    assert streamed.read_bytes() == whole.read_bytes()


def test_an_unfinished_stream_leaves_no_file(tmp_path: Path) -> None:
    result = simulate(ScenarioConfig(duration_s=0.01))
    target = tmp_path / "x.mcap"
    with pytest.raises(RuntimeError), McapStream(target, urdf=result.urdf) as stream:
        stream.add(joints=result.joints, imu=result.imu)
        raise RuntimeError("interrupted")
    with McapStream(target, urdf=result.urdf) as stream:  # no finish(): no file either
        stream.add(joints=result.joints, imu=result.imu)
    assert list(tmp_path.iterdir()) == []
