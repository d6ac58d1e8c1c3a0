"""A still body's gravity once from the whole log (``still_body``, issue 14 item 2).

References: a welded body does not move, so the model with ω = 0 and the mean specific force is
exact (the recorder's truth is the fixed-base dynamics); a shaken, translated or walking body
moves, so the IMU's per-sample signals must be used. The thresholds are physical
(``legid.still_body``); the logs are the recorder's, whose body motion is known by construction.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from legid import AnalysisOptions, analyze
from legid.cli import run
from legid.errors import OptionError
from legid.json_output import to_document
from legid.still_body import BodyMotion, still_motion
from legid.terminal import format_setup
from recorder.config import ShakeMotion
from recorder.scenarios import ScenarioConfig
from tests.conftest import Recorder

SHIPPED = Path(__file__).resolve().parents[1] / "recordings"
#: A body that only translates (no rotation for the gyro to see), 5 mm at the default rates.
TRANSLATING = ScenarioConfig(scenario="shake", profile="realistic", duration_s=2.0, seed=2,
                             shake=ShakeMotion(translation_m=(0.005, 0.005, 0.005),
                                               rotation_rad=(0.0, 0.0, 0.0)))


def test_a_welded_body_is_taken_as_still_by_default() -> None:
    """The shipped realistic hang (welded body, noisy biased IMU) with the defaults."""
    analysis = analyze(SHIPPED / "paper16_hang_realistic.mcap",
                       AnalysisOptions(limbs=("LF",), methods=("direct",)))
    assert analysis.setup.motion.still
    assert not analysis.setup.motion.from_imu
    assert not any("still" in w for w in analysis.warnings)  # a choice, not a warning
    header = " ".join(format_setup(analysis.setup).split())
    assert "decoupling IMU mean (body still" in header
    options = to_document(analysis)["options"]
    assert options["still_body"] is True and options["use_imu"] is True
    # The whole log's mean specific force is gravity (9.81 m/s² in the recorder, plus the
    # accelerometer's residual bias of 1 mg 1σ per axis) along the upright IMU's z.
    up = analysis.setup.motion.up_in_imu
    assert abs(np.linalg.norm(up) - 9.81) < 0.05
    assert np.degrees(np.arccos(up[2] / np.linalg.norm(up))) < 0.5


def test_a_still_bodys_errors_carry_the_accelerometer_bias_only(realistic_hang: Path) -> None:
    """With ω = 0 whatever the gyro reads, a gyro bias moves no estimate of a still body; an
    accelerometer bias tilts its gravity and widens the standard errors."""
    def errors(bias: tuple[float, float]) -> np.ndarray:
        analysis = analyze(realistic_hang, AnalysisOptions(limbs=("LF",), methods=("direct",),
                                                           imu_bias_std=bias, accel_bias="off"))
        assert analysis.setup.motion.still
        return analysis.limbs["LF"].methods["direct"].result.std_errors

    none = errors((0.0, 0.0))
    np.testing.assert_array_equal(errors((0.01, 0.0)), none)
    assert np.max(errors((0.0, 0.05)) / none) > 1.2


def test_a_still_body_matches_the_per_sample_imu_on_an_ideal_log() -> None:
    """The ideal IMU of a welded body reads exactly ω = 0 and gravity: both models are the
    same, and both meet the accuracy target (max(1 %, 1e-3) of the truth)."""
    log = SHIPPED / "paper16_hang.mcap"
    still = analyze(log, AnalysisOptions(limbs=("LF",), methods=("direct",), still_body="on"))
    per_sample = analyze(log, AnalysisOptions(limbs=("LF",), methods=("direct",),
                                              still_body="off"))
    assert still.setup.motion.still and not per_sample.setup.motion.still
    assert not any("still" in w for w in still.warnings)
    limb = still.limbs["LF"]
    assert limb.true_values is not None
    for analysis in (still, per_sample):
        error = np.abs(analysis.limbs["LF"].methods["direct"].result.estimates
                       - limb.true_values)
        assert np.all(error <= np.maximum(0.01 * np.abs(limb.true_values), 1e-3))


@pytest.mark.parametrize("moving", ["ideal_trot", "translating"])
def test_a_moving_body_is_not_taken_as_still(moving: str, ideal_trot: Path,
                                             recorded: Recorder) -> None:
    """A walking body, and one that translates without rotating, keep the per-sample IMU; asked
    to take them as still, the analysis warns that the IMU shows motion."""
    log = ideal_trot if moving == "ideal_trot" else recorded(TRANSLATING)
    auto = analyze(log, AnalysisOptions(limbs=("LF",), methods=("direct",)))
    assert auto.setup.motion.from_imu and not auto.setup.motion.still
    forced = analyze(log, AnalysisOptions(limbs=("LF",), methods=("direct",), still_body="on"))
    assert forced.setup.motion.still
    assert any(w.startswith("`still_body` was asked, but the IMU shows motion")
               for w in forced.warnings)


def test_the_option_takes_auto_on_off(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    log = SHIPPED / "paper16_hang.mcap"
    out = tmp_path / "off.json"
    assert run([str(log), "--limb", "LF", "--methods", "direct", "--still-body", "off",
                "--json", str(out), "--no-rrd", "--quiet"]) == 0
    assert json.loads(out.read_text())["options"]["still_body"] is False
    out = tmp_path / "on.json"
    assert run([str(log), "--limb", "LF", "--methods", "direct", "--still-body",
                "--json", str(out), "--no-rrd", "--quiet"]) == 0
    assert json.loads(out.read_text())["options"]["still_body"] is True
    assert run([str(log), "--still-body", "yes"]) == 2
    assert "--still-body" in capsys.readouterr().err
    with pytest.raises(OptionError, match="still_body"):
        AnalysisOptions(still_body=True).validate()  # type: ignore[arg-type]


@pytest.mark.parametrize(("force", "warned"), [((0.0, 0.0, 9.81), False),
                                               ((0.05, -0.03, 9.80), False),
                                               ((0.0, 0.0, 1.0), True),  # in g, not m/s²
                                               ((0.0, 0.0, 0.0), True)])  # a dead sensor
def test_a_still_body_whose_accelerometer_does_not_read_g_is_warned_of(
        force: tuple[float, float, float], warned: bool) -> None:
    """A body at rest measures |specific force| = g: anything else is the sensor's units or
    scale, said in one line."""
    motion = BodyMotion(gyro_spread=0.0, gyro_mean=0.0, force_mean=np.array(force),
                        force_spread=0.0)
    policy, warnings = still_motion(motion, asked=False)
    assert policy.still and np.array_equal(policy.up_in_imu, np.array(force))
    assert any("accelerometer's units" in w for w in warnings) is warned
