"""The IMU's residual bias σ travels in the log (issue 14 item 5): the recorder writes its
sensor profile's, legid uses it when ``imu_bias_std`` is not given, and a log with an IMU that
does not say gets a warning."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from legid import AnalysisOptions, analyze
from legid.io import read_recording
from legid.schema import META_IMU_BIAS_STD
from recorder.mcap_writer import write_mcap
from recorder.sensors import PROFILES


def test_the_recorder_writes_its_profile_bias(short_hang: Path, realistic_hang: Path) -> None:
    assert json.loads(read_recording(short_hang).metadata[META_IMU_BIAS_STD]) == [0.0, 0.0]
    realistic = PROFILES["realistic"]
    assert json.loads(read_recording(realistic_hang).metadata[META_IMU_BIAS_STD]) == [
        realistic.gyro_bias, realistic.accel_bias]


@pytest.mark.parametrize("value", [None, "[1, -2]", "not json"])
def test_a_log_that_does_not_say_warns(short_hang: Path, tmp_path: Path,
                                       value: str | None) -> None:
    recording = read_recording(short_hang)
    metadata = {k: v for k, v in recording.metadata.items() if k != META_IMU_BIAS_STD}
    if value is not None:
        metadata[META_IMU_BIAS_STD] = value
    path = tmp_path / "no_bias.mcap"
    write_mcap(path, joints=recording.joints, imu=recording.imu, urdf=recording.urdf or "",
               metadata=metadata)
    options = AnalysisOptions(limbs=("LF",), methods=("direct",))
    analysis = analyze(path, options)
    assert analysis.options.imu_bias_std is None
    assert any("`imu_bias_std`" in w and "IMU" in w for w in analysis.warnings)
    given = analyze(path, AnalysisOptions(limbs=("LF",), methods=("direct",),
                                          imu_bias_std=(1e-3, 1e-2)))
    assert not any("`imu_bias_std`" in w for w in given.warnings)
    without_imu = analyze(path, AnalysisOptions(limbs=("LF",), methods=("direct",),
                                                use_imu=False))
    assert not any("`imu_bias_std`" in w for w in without_imu.warnings)
