"""Sensor models: the exact IMU of a simulated body, and the noise of each sensor profile.

The IMU is computed from the body's *actual* simulated motion, consistently with PyBullet's
semi-implicit Euler step: accelerations are forward differences of the velocities PyBullet
integrates (those of the base's centre of mass), ``a[k] = (v[k+1] − v[k]) / dt``, and carried to
the IMU point with rigid-body kinematics at step k. Profiles and their datasheet sources are in
``docs/sensors.md``. Every random draw comes from one ``numpy.random.Generator``, in a fixed order,
so that a seed gives the same bytes every time.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from legid.errors import UsageError
from recorder.rotations import matrix_to_quat_xyzw, quat_multiply
from recorder.sim import GRAVITY, BaseState

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ImuTruth:
    """Exact IMU quantities in the IMU frame, one row per step k (before any noise).

    Attributes:
        omega: (N, 3) angular velocity [rad/s].
        omega_dot: (N, 3) angular acceleration [rad/s²].
        specific_force: (N, 3) f = R_world_imuᵀ (a_imu − g) [m/s²] (+g along up at rest).
        orientation_xyzw: (N, 4) world_from_imu quaternion.
    """

    omega: FloatArray
    omega_dot: FloatArray
    specific_force: FloatArray
    orientation_xyzw: FloatArray


def ideal_imu(
    states: BaseState,
    dt: float,
    *,
    imu_position_in_base: FloatArray,
    base_from_imu: FloatArray,
) -> ImuTruth:
    """The exact IMU signals of steps 0..N−1 from the N+1 base states 0..N.

    Args:
        states: N+1 base states (rows), one per step, the last one after the last step.
        dt: step [s].
        imu_position_in_base: (3,) IMU origin in the base link frame [m].
        base_from_imu: (3, 3) rotation of the IMU frame in the base link frame.
    """
    n = states.position.shape[0] - 1
    if n < 1:
        raise UsageError("an IMU needs at least two simulated steps; lengthen the duration")
    rot = states.world_from_base[:n]  # (N, 3, 3)
    omega_w = states.angular_velocity  # (N+1, 3)
    v_com = states.com_velocity
    p_com = states.com_position[:n]
    p_origin = states.position[:n]
    omega_dot_w = np.diff(omega_w, axis=0) / dt
    a_com = np.diff(v_com, axis=0) / dt
    w = omega_w[:n]
    p_imu = p_origin + np.einsum("nij,j->ni", rot, imu_position_in_base)
    r = p_imu - p_com
    a_imu = a_com + np.cross(omega_dot_w, r) + np.cross(w, np.cross(w, r))
    world_from_imu = rot @ base_from_imu
    gravity = np.array([0.0, 0.0, -GRAVITY])
    to_imu = np.transpose(world_from_imu, (0, 2, 1))
    return ImuTruth(
        omega=np.einsum("nij,nj->ni", to_imu, w),
        omega_dot=np.einsum("nij,nj->ni", to_imu, omega_dot_w),
        specific_force=np.einsum("nij,nj->ni", to_imu, a_imu - gravity),
        orientation_xyzw=_unit_w_positive(
            quat_multiply(states.rotation_xyzw[:n], np.broadcast_to(
                matrix_to_quat_xyzw(base_from_imu), (n, 4)))
        ),
    )


def _unit_w_positive(q: FloatArray) -> FloatArray:
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    return q * np.where(q[:, 3:4] < 0, -1.0, 1.0)


@dataclass(frozen=True)
class SensorProfile:
    """Noise of every sensor; zeros everywhere is the ``ideal`` profile.

    Attributes:
        name: profile name.
        encoder_bits: absolute encoder resolution per turn (0: not quantised).
        velocity_from_encoder: velocity = backward difference of the measured position
            (what a drive reports) instead of the simulator's exact velocity.
        torque_noise: joint-torque sensor white noise, standard deviation [N·m].
        gyro_noise_density: [rad/s/√Hz]; gyro_bias: 1σ of a constant per-axis bias [rad/s].
        accel_noise_density: [m/s²/√Hz]; accel_bias: 1σ of a constant per-axis bias [m/s²].
        actuator_noise: white noise of the torque the drives apply, standard deviation [N·m]
            (``hang`` and ``shake``): it moves the robot and the torque sensor measures it, so
            the analyzer's model stays exact, but the motion of a periodic excitation no longer
            repeats to within an encoder step (``docs/sensors.md``).
    """

    name: str
    encoder_bits: int = 0
    velocity_from_encoder: bool = False
    torque_noise: float = 0.0
    gyro_noise_density: float = 0.0
    gyro_bias: float = 0.0
    accel_noise_density: float = 0.0
    accel_bias: float = 0.0
    actuator_noise: float = 0.0

    @property
    def is_ideal(self) -> bool:
        """True when the profile adds nothing."""
        return self == SensorProfile(self.name)


_DEG = np.pi / 180.0
_G = GRAVITY  # [m/s²] standard gravity, the unit of datasheet "g"

# Sources and reasoning for every number: docs/sensors.md.
_PROFILES: dict[str, SensorProfile] = {
    "ideal": SensorProfile("ideal"),
    # A BMI088-class MEMS IMU after the usual calibration (at-rest gyro bias estimate, six-position
    # accelerometer calibration): datasheet noise densities, residual biases.
    "realistic": SensorProfile(
        "realistic",
        encoder_bits=19,
        velocity_from_encoder=True,
        torque_noise=0.05,
        gyro_noise_density=0.014 * _DEG,
        gyro_bias=0.05 * _DEG,
        accel_noise_density=175e-6 * _G,
        accel_bias=1e-3 * _G,
        actuator_noise=0.005,
    ),
}
PROFILES: dict[str, SensorProfile] = {
    **_PROFILES,
    # The same IMU straight out of the box: the datasheet's typical zero-rate and zero-g offsets.
    "realistic-uncalibrated": replace(
        _PROFILES["realistic"], name="realistic-uncalibrated",
        gyro_bias=1.0 * _DEG, accel_bias=20e-3 * _G,
    ),
}


def profile(name: str) -> SensorProfile:
    """The profile called ``name``.

    Raises:
        UsageError: unknown name.
    """
    if name not in PROFILES:
        raise UsageError(f"unknown sensor profile {name!r}; expected one of {sorted(PROFILES)}")
    return PROFILES[name]


def measure_joints(
    position: FloatArray,
    velocity: FloatArray,
    torque: FloatArray,
    prof: SensorProfile,
    rng: np.random.Generator,
    dt: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Encoder and torque-sensor readings of the exact (N, J) position, velocity and torque.

    Position is quantised to ``2π / 2^bits``; velocity is the backward difference of the
    measured position when the profile says so (the first sample keeps the exact value);
    torque gets white Gaussian noise.
    """
    q = position.copy()
    dq = velocity.copy()
    tau = torque.copy()
    if prof.encoder_bits > 0:
        step = 2.0 * np.pi / 2.0**prof.encoder_bits
        q = np.round(position / step) * step
    if prof.velocity_from_encoder and q.shape[0] > 1:
        dq[1:] = np.diff(q, axis=0) / dt
    if prof.torque_noise > 0.0:
        tau = tau + rng.normal(0.0, prof.torque_noise, size=tau.shape)
    return q, dq, tau


def measure_imu(
    omega: FloatArray,
    specific_force: FloatArray,
    prof: SensorProfile,
    rng: np.random.Generator,
    rate_hz: float,
) -> tuple[FloatArray, FloatArray]:
    """Gyro and accelerometer readings of the exact (M, 3) signals sampled at ``rate_hz``.

    Discrete white noise σ = density·√rate (the continuous-to-discrete rule of Kalibr's IMU
    noise model) plus a constant bias per axis drawn once.
    """
    gyro = omega.copy()
    accel = specific_force.copy()
    if prof.gyro_bias > 0.0:
        gyro = gyro + rng.normal(0.0, prof.gyro_bias, size=3)
    if prof.accel_bias > 0.0:
        accel = accel + rng.normal(0.0, prof.accel_bias, size=3)
    if prof.gyro_noise_density > 0.0:
        gyro = gyro + rng.normal(0.0, prof.gyro_noise_density * np.sqrt(rate_hz), gyro.shape)
    if prof.accel_noise_density > 0.0:
        accel = accel + rng.normal(
            0.0, prof.accel_noise_density * np.sqrt(rate_hz), accel.shape
        )
    return gyro, accel


class SensorStream:
    """A sensor profile applied block by block, with the same result whatever the block sizes.

    Each noise source draws from its own generator (spawned from ``seed``): torque noise, the
    two IMU biases (drawn once, at the start), gyro noise, accelerometer noise. Velocities from
    the encoder are backward differences that carry across blocks.

    Args:
        prof: the profile. seed: the recording's seed. dt: joint sample period [s].
        imu_rate_hz: IMU rate [Hz].
    """

    def __init__(self, prof: SensorProfile, seed: int, dt: float, imu_rate_hz: float) -> None:
        self._prof = prof
        self._dt = dt
        self._rate = imu_rate_hz
        torque, bias, gyro, accel = (
            np.random.default_rng(child) for child in np.random.SeedSequence(seed).spawn(4)
        )
        self._torque_rng, self._gyro_rng, self._accel_rng = torque, gyro, accel
        self._gyro_bias = (bias.normal(0.0, prof.gyro_bias, size=3) if prof.gyro_bias > 0.0
                           else np.zeros(3))
        self._accel_bias = (bias.normal(0.0, prof.accel_bias, size=3) if prof.accel_bias > 0.0
                            else np.zeros(3))
        self._last_q: FloatArray | None = None

    @property
    def accel_bias(self) -> FloatArray | None:
        """(3,) the accelerometer's constant bias drawn [m/s²], None when the profile has none
        (the log's truth)."""
        return self._accel_bias.copy() if self._prof.accel_bias > 0.0 else None

    def joints(
        self, position: FloatArray, velocity: FloatArray, torque: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Readings of the next (m, J) exact positions, velocities and torques
        (see :func:`measure_joints`)."""
        prof = self._prof
        q = position.copy()
        dq = velocity.copy()
        tau = torque.copy()
        if prof.encoder_bits > 0:
            step = 2.0 * np.pi / 2.0**prof.encoder_bits
            q = np.round(position / step) * step
        if prof.velocity_from_encoder and len(q):
            previous = q[:1] if self._last_q is None else self._last_q[None, :]
            backward = np.diff(np.concatenate([previous, q]), axis=0) / self._dt
            dq = backward if self._last_q is not None else np.concatenate([dq[:1], backward[1:]])
        if len(q):
            self._last_q = q[-1].copy()
        if prof.torque_noise > 0.0:
            tau = tau + self._torque_rng.normal(0.0, prof.torque_noise, size=tau.shape)
        return q, dq, tau

    def imu(self, omega: FloatArray, specific_force: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Gyro and accelerometer readings of the next (M, 3) exact IMU samples
        (see :func:`measure_imu`)."""
        prof = self._prof
        gyro = omega + self._gyro_bias if prof.gyro_bias > 0.0 else omega.copy()
        accel = (specific_force + self._accel_bias if prof.accel_bias > 0.0
                 else specific_force.copy())
        if prof.gyro_noise_density > 0.0:
            gyro = gyro + self._gyro_rng.normal(
                0.0, prof.gyro_noise_density * np.sqrt(self._rate), gyro.shape)
        if prof.accel_noise_density > 0.0:
            accel = accel + self._accel_rng.normal(
                0.0, prof.accel_noise_density * np.sqrt(self._rate), accel.shape)
        return gyro, accel


class ActuatorNoise:
    """The drives' torque noise of a profile, block by block (same draws whatever the blocks).

    Its generator is the fifth child of ``SeedSequence(seed)`` (the four of
    :class:`SensorStream` keep their draws).

    Args:
        prof: the profile (``actuator_noise`` [N·m]). seed: the recording's seed.
        joints: J, the number of joints.
    """

    def __init__(self, prof: SensorProfile, seed: int, joints: int) -> None:
        self._sigma = prof.actuator_noise
        self._joints = joints
        self._rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(5)[4])

    def block(self, m: int) -> FloatArray | None:
        """(m, J) the noise of the next ``m`` samples' applied torques [N·m]; None without."""
        if self._sigma <= 0.0:
            return None
        return self._rng.normal(0.0, self._sigma, size=(m, self._joints))
