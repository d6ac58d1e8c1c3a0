"""The log contract shared by ``legid-record`` (writer) and ``legid-analyze`` (reader).

Topics, message types and metadata keys live here and nowhere else; see ``docs/log-contract.md``.
"""

from __future__ import annotations

from typing import Final, Literal

FORMAT_VERSION: Final = "1"

#: Standard gravity [m/s²]: the one constant of the simulator, the recorder's IMU model and the
#: analyzer's fixed-body model (a log without IMU). Two constants (9.81 and 9.80665) alone move a
#: fixed-base identification by up to 12σ on ideal data.
STANDARD_GRAVITY: Final = 9.80665

# Topics and their ROS 2 message types.
JOINT_STATES_TOPIC: Final = "/joint_states"
IMU_TOPIC: Final = "/imu/data"
ROBOT_DESCRIPTION_TOPIC: Final = "/robot_description"
CONTACT_TOPIC_PREFIX: Final = "/contacts/"
COMMANDED_TORQUE_TOPIC: Final = "/commands/joint_torque"
TF_TOPIC: Final = "/tf"
TF_STATIC_TOPIC: Final = "/tf_static"

JOINT_STATE_TYPE: Final = "sensor_msgs/msg/JointState"
IMU_TYPE: Final = "sensor_msgs/msg/Imu"
STRING_TYPE: Final = "std_msgs/msg/String"
WRENCH_STAMPED_TYPE: Final = "geometry_msgs/msg/WrenchStamped"
TF_MESSAGE_TYPE: Final = "tf2_msgs/msg/TFMessage"

# MCAP profile and encodings.
MCAP_PROFILE: Final = "ros2"
SCHEMA_ENCODING: Final = "ros2msg"
MESSAGE_ENCODING: Final = "cdr"

URDF_ATTACHMENT_NAME: Final = "robot.urdf"
URDF_MEDIA_TYPE: Final = "application/xml"

# Metadata record "legid": the recording's facts, every value a string.
METADATA_NAME: Final = "legid"
META_FORMAT_VERSION: Final = "format_version"
META_ROBOT: Final = "robot"
META_SCENARIO: Final = "scenario"
META_SEED: Final = "seed"
META_PROFILE: Final = "sensor_profile"
META_JOINT_RATE_HZ: Final = "joint_rate_hz"
META_IMU_RATE_HZ: Final = "imu_rate_hz"
META_DURATION_S: Final = "duration_s"
META_BASE_LINK: Final = "base_link"
META_IMU_LINK: Final = "imu_link"
META_LIMBS: Final = "limbs"  # JSON object: limb name -> list of joint names, base to tip
META_FEET: Final = "feet"  # JSON object: limb name -> foot link name
META_FRICTION_MODEL: Final = "friction_model"  # JSON list of the terms, e.g. ["fv", "fc"]
META_EXCITATION: Final = "excitation"  # JSON description of the excitation
META_RECORDER_VERSION: Final = "recorder_version"
# How the log's velocity-type signals (JointState velocity, IMU gyro) relate in time to the
# positions: "instantaneous" (sampled at the stamp; the default for logs that do not say) or
# "backward_difference" (the mean over the previous sample interval, i.e. half a sample late: what
# a semi-implicit-Euler simulator such as PyBullet integrates with, and what many drives report).
META_VELOCITY_CONVENTION: Final = "velocity_convention"
# JSON list [gyro [rad/s], accelerometer [m/s²]]: 1σ per axis of the IMU's constant residual
# biases after calibration (what `imu_bias_std` gives the analyzer; the recorder's profile).
META_IMU_BIAS_STD: Final = "imu_bias_std"
VelocityConvention = Literal["instantaneous", "backward_difference"]
VELOCITY_INSTANTANEOUS: Final = "instantaneous"
VELOCITY_BACKWARD_DIFFERENCE: Final = "backward_difference"
VELOCITY_CONVENTIONS: Final[tuple[VelocityConvention, ...]] = (
    VELOCITY_INSTANTANEOUS, VELOCITY_BACKWARD_DIFFERENCE,
)

# Metadata record "legid.truth": the simulator's true parameters, every value a JSON string.
TRUTH_METADATA_NAME: Final = "legid.truth"
TRUTH_PARAMETERS: Final = "parameters"  # JSON object: parameter name -> value (SI)
TRUTH_FRAME: Final = "inertia_frame"  # "joint": inertia about the joint frame, as pinocchio
# JSON [x, y, z]: the accelerometer's constant bias drawn for this log [m/s², IMU axes]
TRUTH_ACCEL_BIAS: Final = "imu_accel_bias"

# Standard parameter names per body, in pinocchio's order (about the joint frame).
INERTIAL_PARAMETER_SUFFIXES: Final = (
    "m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz",
)
# Per-joint parameters: viscous, Coulomb, offset friction and rotor (armature) inertia.
JOINT_PARAMETER_SUFFIXES: Final = ("fv", "fc", "fo", "ia")


def inertial_parameter_name(link: str, suffix: str) -> str:
    """``"<link>.<suffix>"``, e.g. ``"LF_THIGH.mc_x"``."""
    if suffix not in INERTIAL_PARAMETER_SUFFIXES:
        raise ValueError(f"unknown inertial parameter {suffix!r}")
    return f"{link}.{suffix}"


def joint_parameter_name(joint: str, suffix: str) -> str:
    """``"<joint>.<suffix>"``, e.g. ``"LF_KFE.fc"``."""
    if suffix not in JOINT_PARAMETER_SUFFIXES:
        raise ValueError(f"unknown joint parameter {suffix!r}")
    return f"{joint}.{suffix}"
