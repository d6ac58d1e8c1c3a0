"""Issue 15 item 6: the recorder writes its MCAP as it simulates, with the same bytes.

The reference is a file made before the streaming writer existed: the shipped
``recordings/paper16_hang.mcap`` (whole arrays, one sorted write). The block-by-block writer
must give the same bytes, also when the IMU's samples straddle block boundaries.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from recorder.mcap_writer import McapStream, write_mcap
from recorder.scenarios import ScenarioConfig, record, simulate

SHIPPED = Path(__file__).resolve().parents[1] / "recordings" / "paper16_hang.mcap"
#: sha256 of the shipped file as the in-memory writer made it (before streaming).
SHIPPED_SHA256 = "96b13f0e6375d19adbb74088c112e202733de7d888cc1e1a02f1636c87823833"


def test_the_shipped_recording_is_the_one_made_before_streaming() -> None:
    assert hashlib.sha256(SHIPPED.read_bytes()).hexdigest() == SHIPPED_SHA256


@pytest.mark.slow
def test_streamed_recording_equals_the_shipped_file_byte_for_byte(tmp_path: Path) -> None:
    out = tmp_path / "hang.mcap"
    record(ScenarioConfig(scenario="hang", profile="ideal", seed=1, duration_s=4.0), out)
    assert out.read_bytes() == SHIPPED.read_bytes()


def test_blocks_give_the_bytes_of_one_whole_write(tmp_path: Path) -> None:
    # 2.5 s = 3 blocks of 1000 samples; an IMU every 3rd sample straddles the block edges;
    # realistic sensors add /commands/joint_torque and noise drawn block by block.
    config = ScenarioConfig(scenario="shake", profile="realistic", seed=4, duration_s=2.5,
                            imu_rate_hz=1000.0 / 3)
    streamed = tmp_path / "streamed.mcap"
    record(config, streamed)
    result = simulate(config)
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
