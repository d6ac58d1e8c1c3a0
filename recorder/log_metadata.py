"""The ``legid`` metadata record of a recording (``legid.schema``'s keys): robot, scenario,
rates, limbs and feet, friction model, the drive's description, conventions, IMU bias σ.
"""

from __future__ import annotations

import json
from importlib import metadata as _dist
from typing import Any

from legid import schema
from legid.model import RobotModel
from recorder import sensors
from recorder.blocks import JointFriction
from recorder.config import ScenarioConfig


def log_metadata(
    config: ScenarioConfig, model: RobotModel, robot: str, drive: dict[str, Any],
    joint_friction: JointFriction,
) -> dict[str, str]:
    friction = ["fv", "fc"] + (["fo"] if config.fo != 0.0 else [])
    excitation: dict[str, Any] = {"scenario_drive": drive}
    if joint_friction.stiction or joint_friction.substeps != 1:
        # absent: explicit Coulomb friction, one simulator step per sample (the former model)
        excitation["joint_friction"] = joint_friction.describe()
    if config.scenario == "shake":
        excitation["base_motion"] = config.shake.describe()
    return {
        schema.META_FORMAT_VERSION: schema.FORMAT_VERSION,
        schema.META_ROBOT: robot,
        schema.META_SCENARIO: config.scenario,
        schema.META_SEED: str(config.seed),
        schema.META_PROFILE: config.profile,
        schema.META_JOINT_RATE_HZ: repr(float(config.joint_rate_hz)),
        schema.META_IMU_RATE_HZ: repr(float(config.imu_rate_hz)),
        schema.META_DURATION_S: repr(float(config.duration_s)),
        schema.META_BASE_LINK: model.base_link,
        schema.META_IMU_LINK: model.imu_link or model.base_link,
        schema.META_LIMBS: json.dumps({limb.name: list(limb.joints) for limb in model.limbs}),
        schema.META_FEET: json.dumps({limb.name: limb.foot for limb in model.limbs}),
        schema.META_FRICTION_MODEL: json.dumps(friction),
        schema.META_EXCITATION: json.dumps(excitation),
        schema.META_RECORDER_VERSION: _recorder_version(),
        # PyBullet's semi-implicit Euler: q[k+1] = q[k] + dt·v[k+1], so every recorded velocity
        # (joints and gyro) is the backward difference of its position; the accelerations the
        # dynamics produce at sample k are the forward differences (v[k+1] − v[k]) / dt.
        schema.META_VELOCITY_CONVENTION: schema.VELOCITY_BACKWARD_DIFFERENCE,
        # The IMU's constant residual biases (1σ per axis: gyro [rad/s], accelerometer [m/s²])
        # that the sensor profile draws: the analyzer puts them in the standard errors.
        schema.META_IMU_BIAS_STD: json.dumps([sensors.profile(config.profile).gyro_bias,
                                              sensors.profile(config.profile).accel_bias]),
    }


def _recorder_version() -> str:
    try:
        return _dist.version("legid")
    except _dist.PackageNotFoundError:  # running from a source tree that is not installed
        return "unknown"


__all__ = ["log_metadata"]
