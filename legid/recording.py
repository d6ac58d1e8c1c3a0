"""In-memory form of a log: what ``legid.io`` reads and ``recorder`` writes.

Arrays only, never a Python object per message. Time axis first, float64, SI units; stamps are
int64 nanoseconds (``t_ns``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class JointSamples:
    """Joint measurements on one clock.

    Attributes:
        t_ns: (N,) stamps [ns].
        names: J joint names, the column order of every array.
        position: (N, J) [rad] (or [m] for prismatic joints).
        velocity: (N, J) [rad/s], or None when the log has none.
        effort: (N, J) measured joint torque [N·m], or None when the log has none.
    """

    t_ns: IntArray
    names: tuple[str, ...]
    position: FloatArray
    velocity: FloatArray | None
    effort: FloatArray | None


@dataclass(frozen=True)
class ImuSamples:
    """IMU measurements, in the IMU frame ``frame_id``.

    Attributes:
        t_ns: (M,) stamps [ns].
        frame_id: the IMU link's name.
        orientation_xyzw: (M, 4) world_from_imu quaternion, or None when the IMU gives none.
        angular_velocity: (M, 3) gyro [rad/s].
        linear_acceleration: (M, 3) specific force [m/s²] (≈ +9.81 along up at rest).
    """

    t_ns: IntArray
    frame_id: str
    orientation_xyzw: FloatArray | None
    angular_velocity: FloatArray
    linear_acceleration: FloatArray


@dataclass(frozen=True)
class WrenchSamples:
    """A stamped wrench stream (e.g. a foot's ground-truth contact wrench).

    Attributes:
        t_ns: (K,) stamps [ns].
        frame_id: frame the wrench is expressed in.
        force: (K, 3) [N]; torque: (K, 3) [N·m].
    """

    t_ns: IntArray
    frame_id: str
    force: FloatArray
    torque: FloatArray


@dataclass(frozen=True)
class PoseSamples:
    """A stamped pose stream ``parent_from_child`` (e.g. the simulator's true body pose, ``/tf``).

    Attributes:
        t_ns: (K,) stamps [ns].
        parent_frame, child_frame: frame names.
        translation: (K, 3) [m]; rotation_xyzw: (K, 4) unit quaternions.
    """

    t_ns: IntArray
    parent_frame: str
    child_frame: str
    translation: FloatArray
    rotation_xyzw: FloatArray


@dataclass(frozen=True)
class Recording:
    """Everything legid uses from one log.

    Attributes:
        joints: measured joint states (the analysis clock).
        imu: IMU samples, or None when the log has no IMU (the body is then assumed fixed).
        contacts: foot name -> ground-truth contact wrench, where the log has them.
        commanded: commanded joint torques, where the log has them.
        base_pose: world_from_base poses (``/tf``), where the log has them.
        urdf: the robot description (attachment or ``/robot_description``), or None.
        metadata: the ``legid`` metadata record (empty for logs of other tools).
        truth: true parameters (name -> SI value) from ``legid.truth``, or None.
        source: the path that was read.
        warnings: what was noticed while reading and is still usable (gaps, resampling...).
    """

    joints: JointSamples
    imu: ImuSamples | None
    contacts: Mapping[str, WrenchSamples] = field(default_factory=dict)
    commanded: JointSamples | None = None
    base_pose: PoseSamples | None = None
    urdf: str | None = None
    metadata: Mapping[str, str] = field(default_factory=dict)
    truth: Mapping[str, float] | None = None
    source: str = ""
    warnings: tuple[str, ...] = ()
