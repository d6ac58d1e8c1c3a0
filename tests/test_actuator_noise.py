"""The drives' torque noise of the realistic profile (issue 14 item 9, a long log).

Without it the simulated Table II hang is exactly periodic after ~2 minutes (every 2 s period
repeats to 1e-4 of an encoder step), so the encoder's quantization error repeats in every period
and no longer averages down (``docs/results.md`` §2, "A long log"). The noise is applied to the
robot and measured by the torque sensor: the recorded torques must still close the rigid-body
dynamics (pinocchio RNEA) of the recorded motion.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from recorder import sensors
from recorder.scenarios import ScenarioConfig, simulate
from tests.test_recorder_physics import CLOSURE_TOL, closure_error

SIGMA = sensors.PROFILES["realistic"].actuator_noise  # [N·m]
DURATION_S = 1.0


@pytest.fixture
def drive_noise_only(monkeypatch: pytest.MonkeyPatch) -> str:
    """A profile with the realistic actuator noise and exact sensors."""
    name = "test-actuator-only"
    monkeypatch.setitem(sensors.PROFILES, name,
                        dataclasses.replace(sensors.PROFILES["ideal"], name=name,
                                            actuator_noise=SIGMA))
    return name


@pytest.mark.parametrize("scenario", ["hang", "shake"])
def test_applied_noisy_torques_close_the_dynamics_of_the_motion(
    drive_noise_only: str, scenario: str
) -> None:
    result = simulate(ScenarioConfig(scenario=scenario, profile=drive_noise_only, seed=3,
                                     duration_s=DURATION_S))
    errors = closure_error(result)
    assert np.all(np.median(errors, axis=0) < CLOSURE_TOL)


def test_the_applied_torque_is_the_drive_torque_plus_white_noise(drive_noise_only: str) -> None:
    exact = simulate(ScenarioConfig(scenario="hang", profile="ideal", duration_s=DURATION_S))
    noisy = simulate(ScenarioConfig(scenario="hang", profile=drive_noise_only, seed=3,
                                    duration_s=DURATION_S))
    # Table II torques are open loop: what the drive adds is the noise alone
    noise = noisy.tau - exact.tau
    n = noise.size
    assert abs(np.std(noise) / SIGMA - 1.0) < 5.0 / np.sqrt(2 * n)  # 5σ of the sample std
    assert abs(np.mean(noise)) < 5.0 * SIGMA / np.sqrt(n)
    lag1 = np.mean([np.corrcoef(c[1:], c[:-1])[0, 1] for c in noise.T])
    assert abs(lag1) < 5.0 / np.sqrt(noise.shape[0])  # white
    assert np.max(np.abs(noisy.q - exact.q)) > 2 * np.pi / 2**19  # it moves the robot
    # /commands/joint_torque keeps the drive's command, without the noise
    assert noisy.commanded.effort is not None
    np.testing.assert_array_equal(noisy.commanded.effort, exact.tau)
    # the ideal profile has none: its motion is the exact one
    assert sensors.PROFILES["ideal"].actuator_noise == 0.0


def test_the_noise_does_not_change_the_other_draws() -> None:
    # the sensors' four generators keep their streams (the fifth child is the drives')
    stream = sensors.SensorStream(sensors.PROFILES["realistic"], seed=7, dt=1e-3,
                                  imu_rate_hz=1000.0)
    torque, bias, _, _ = (np.random.default_rng(c)
                          for c in np.random.SeedSequence(7).spawn(4))
    prof = sensors.PROFILES["realistic"]
    expected_gyro = bias.normal(0.0, prof.gyro_bias, size=3)
    expected_accel = bias.normal(0.0, prof.accel_bias, size=3)
    assert stream.accel_bias is not None
    np.testing.assert_array_equal(stream.accel_bias, expected_accel)
    assert np.all(np.isfinite(expected_gyro))
    drives = sensors.ActuatorNoise(prof, seed=7, joints=4)
    first = drives.block(3)
    assert first is not None
    again = sensors.ActuatorNoise(prof, seed=7, joints=4)
    parts = [again.block(1), again.block(2)]
    assert all(p is not None for p in parts)
    np.testing.assert_array_equal(first, np.concatenate([p for p in parts if p is not None]))
    assert not np.allclose(first, torque.normal(0.0, prof.torque_noise, size=(3, 4)))
