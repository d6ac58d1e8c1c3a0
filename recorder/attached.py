"""``hang`` and ``shake``: the body welded or moved by a constraint, the feet free.

The simulation runs block by block (:class:`recorder.blocks.StepBlock`), so a recording of any
duration is simulated in bounded memory; the drives (open-loop torques, or PD + feed-forward
along a Fourier trajectory) are evaluated as the run goes.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from legid.errors import SimulationError, UsageError
from recorder import excitation as exc
from recorder.blocks import JointFriction, StepBlock
from recorder.sensors import ActuatorNoise, profile
from recorder.sim import Simulation

if TYPE_CHECKING:
    from recorder.config import ScenarioConfig

FloatArray = NDArray[np.float64]

MULTISINE_FREQUENCIES_HZ = (0.25, 0.5, 0.75, 1.0)  # [Hz] around Table II's 0.5 Hz
PIN_MAX_FORCE = 1.0e6  # [N] the shake constraint must never saturate
CONTROL_BANDWIDTH_HZ = 8.0  # [Hz] joint PD for trajectory excitations
CONTROL_DAMPING = 1.0  # critical damping of the joint PD
MASS_MATRIX_REFRESH = 10  # [samples] between evaluations of M(q_d) in the Fourier drive's PD

__all__ = ["AttachedRun"]


class AttachedRun:
    """A ``hang`` or ``shake`` run of ``n`` samples of ``dt`` [s].

    Attributes (known before the run): ``names``, ``lower``, ``upper`` (J,) joint limits,
    ``drive`` (JSON description), ``commanded_speed`` ((J,) peak commanded |q̇| or None).
    """

    def __init__(
        self,
        config: ScenarioConfig,
        urdf_text: str,
        urdf_dir: Path | None,
        mesh_paths: Sequence[Path],
        n: int,
        dt: float,
        rng: np.random.Generator,
        friction: JointFriction,
    ) -> None:
        self._config = config
        self._urdf = (urdf_text, urdf_dir, tuple(mesh_paths))
        self._n, self._dt = n, dt
        self._friction = friction
        self._origin = np.array([0.0, 0.0, config.base_height_m])
        self._helper = Simulation(urdf_text, dt=dt, fixed_base=True, base_position=self._origin,
                                  urdf_dir=urdf_dir, mesh_paths=mesh_paths)
        try:
            self.names = self._helper.joint_names
            self.lower, self.upper = self._helper.lower, self._helper.upper
            self._drive = _make_drive(config, self.names, self._helper, rng, friction,
                                      urdf_text)
        except BaseException:
            self._helper.close()
            raise
        self.drive: dict[str, Any] = self._drive.describe()
        self.commanded_speed = self._drive.peak_speed()

    def blocks(self, size: int) -> Iterator[StepBlock]:
        """Simulate, ``size`` samples per block (the helper closes when the run ends).

        The drives apply their torque plus the profile's actuator noise; the block's ``tau``
        is the torque applied (what the torque sensor measures), its ``command`` the drives'."""
        config, (text, folder, paths) = self._config, self._urdf
        actuator = ActuatorNoise(profile(config.profile), config.seed, len(self.names))
        n, dt, f = self._n, self._dt, self._friction
        fixed = config.scenario == "hang"
        origin = self._origin
        h = dt / f.substeps
        fv, fo = f.fv, f.fo
        try:
            with Simulation(text, dt=h, fixed_base=fixed, base_position=origin,
                            urdf_dir=folder, mesh_paths=paths) as sim:
                q0, v0 = self._drive.initial_state()
                sim.reset_joints(q0, v0)
                if f.stiction:
                    sim.set_coulomb(f.fc)
                explicit_fc = None if f.stiction else f.fc
                if not fixed:
                    p, r = config.shake.pose(0.0, origin)
                    sim.pin_base(p, r, PIN_MAX_FORCE)
                q_prev, dq_prev = sim.joint_state()
                row_prev = sim.base_sample()
                for k0 in range(0, n, size):
                    m = min(size, n - k0)
                    j = len(self.names)
                    q, dq = np.empty((m + 1, j)), np.empty((m + 1, j))
                    tau = np.empty((m, j))
                    rows = np.empty((m + 1, 13))
                    target_p, target_r = np.empty((m, 3)), np.empty((m, 3, 3))
                    q[0], dq[0], rows[0] = q_prev, dq_prev, row_prev
                    if fixed:
                        target_p[:], target_r[:] = origin, np.eye(3)
                    drive, joint_state, base_sample = self._drive.torque, sim.joint_state, \
                        sim.base_sample
                    noise = actuator.block(m)
                    command = None if noise is None else np.empty((m, j))
                    for i in range(m):
                        t = (k0 + i) * dt
                        tau[i] = drive(k0 + i, t, q[i], dq[i])
                        if command is not None and noise is not None:
                            command[i] = tau[i]
                            tau[i] += noise[i]
                        if fixed and f.substeps == 1:  # the common case, without a call layer
                            v = dq[i]
                            if explicit_fc is None:
                                sim.step(tau[i] - fv * v - fo)
                            else:
                                sim.step(tau[i] - fv * v - explicit_fc * np.sign(v) - fo)
                        else:
                            move = None
                            if not fixed:
                                target_p[i], target_r[i] = config.shake.pose(t, origin)

                                def move(s: int, t: float = t) -> None:
                                    p, r = config.shake.pose(t + (s + 1) * h, origin)
                                    sim.move_pin(p, r, PIN_MAX_FORCE)
                            sim.advance(tau[i], dq[i], f.fv, f.fo, explicit_fc, f.substeps, move)
                        q[i + 1], dq[i + 1] = joint_state()
                        if not fixed:
                            rows[i + 1] = base_sample()
                    if fixed:  # a welded base does not move: its state is the first one
                        rows[1:] = rows[0]
                    q_prev, dq_prev, row_prev = q[m], dq[m], rows[m]
                    yield StepBlock(k0, q, dq, tau, sim.base_states(rows), target_p, target_r, {},
                                    command)
        finally:
            self._helper.close()

    def close(self) -> None:
        """Release the helper simulation (idempotent)."""
        self._helper.close()


# ---------------------------------------------------------------------- drives
class _TorqueDrive:
    """Open-loop motor torques (Table II, user sinusoids, multisine); starts at equilibrium."""

    def __init__(self, source: exc.TorqueSinusoids | exc.TorqueMultisine, q0: FloatArray):
        self._source = source
        self._q0 = q0

    def initial_state(self) -> tuple[FloatArray, FloatArray]:
        return self._q0, np.zeros_like(self._q0)

    def torque(self, k: int, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        return self._source.torque(t)

    def peak_speed(self) -> FloatArray | None:
        return None  # open-loop torques command no motion

    def describe(self) -> dict[str, Any]:
        out = self._source.describe()
        out["initial_posture"] = "static equilibrium under the bias torques, at rest"
        out["q0"] = self._q0.tolist()
        return out


class _TrajectoryDrive:
    """Computed-torque tracking of a Fourier trajectory: feed-forward (fixed-base inverse
    dynamics + friction) and a PD through the mass matrix, M̂ (w² e + 2ζw ė).

    The PD acts on every mode of the leg at the same bandwidth w, so the explicit control step
    stays stable however light a mode is: h·2ζw = 0.1 at 1 kHz. A diagonal PD with gains from
    diag M (the former law) is unstable once h·λ_max(M⁻¹K_d) > 2: mini_cheetah's legs, whose
    lightest mode (0.12 g·m²) is 270× lighter than the hip's diagonal, reached 11 and spun at
    PyBullet's 100 rad/s velocity cap in the first steps. M̂ = M(q_d) is refreshed every
    :data:`MASS_MATRIX_REFRESH` samples (the posture moves < 0.05 rad between refreshes).
    """

    def __init__(
        self, trajectory: exc.FourierTrajectory, helper: Simulation, friction: JointFriction
    ) -> None:
        self._trajectory = trajectory
        self._helper = helper  # kept open for the feed-forward inverse dynamics of the run
        self._w = 2.0 * np.pi * CONTROL_BANDWIDTH_HZ
        self._friction = friction
        self._mass = helper.mass_matrix(trajectory.state(0.0)[0])

    def initial_state(self) -> tuple[FloatArray, FloatArray]:
        q0, dq0, _ = self._trajectory.state(0.0)
        return q0, dq0

    def torque(self, k: int, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        qd, dqd, ddqd = self._trajectory.state(t)
        f, w = self._friction, self._w
        if k % MASS_MATRIX_REFRESH == 0:
            self._mass = self._helper.mass_matrix(qd)
        ff = (self._helper.inverse_dynamics(qd, dqd, ddqd) + f.fv * dqd + f.fc * np.sign(dqd)
              + f.fo)
        return ff + self._mass @ (w * w * (qd - q) + 2.0 * CONTROL_DAMPING * w * (dqd - v))

    def peak_speed(self) -> FloatArray:
        """(J,) max |q̇_d| over one period of the trajectory [rad/s]."""
        period = 2.0 * np.pi / self._trajectory.omega_f
        t = np.linspace(0.0, period, 2001)
        return np.max(np.abs([self._trajectory.state(x)[1] for x in t]), axis=0)

    def describe(self) -> dict[str, Any]:
        out = self._trajectory.describe()
        out["controller"] = {
            "law": "tau = ID_fixed_base(qd, dqd, ddqd) + friction(dqd) "
            "+ M(qd) (w^2 (qd - q) + 2 zeta w (dqd - dq))",
            "bandwidth_hz": CONTROL_BANDWIDTH_HZ, "damping": CONTROL_DAMPING,
            "mass_matrix_refresh_samples": MASS_MATRIX_REFRESH,
        }
        return out


class _FileDrive:
    """A ``legid-excite`` file tracked by computed torque: feed-forward fixed-base inverse
    dynamics + friction, and ``M(q_d) (w² e + 2ζw ė)`` (the error dynamics decouple; the
    diagonal PD of :class:`_TrajectoryDrive` made paper16's straight hanging legs oscillate at
    the effort limit within 5 steps), the motor torque clipped to the URDF's effort limits."""

    def __init__(self, trajectory: exc.SampledTrajectory, helper: Simulation,
                 friction: JointFriction, effort: FloatArray) -> None:
        self._trajectory = trajectory
        self._helper = helper  # kept open for the feed-forward and the mass matrix
        self._friction = friction
        self._effort = effort
        self._w = 2.0 * np.pi * CONTROL_BANDWIDTH_HZ

    def initial_state(self) -> tuple[FloatArray, FloatArray]:
        q0, dq0, _ = self._trajectory.state(0.0)
        return q0, dq0

    def torque(self, k: int, t: float, q: FloatArray, v: FloatArray) -> FloatArray:
        qd, dqd, ddqd = self._trajectory.state(t)
        f, w = self._friction, self._w
        ff = (self._helper.inverse_dynamics(qd, dqd, ddqd) + f.fv * dqd + f.fc * np.sign(dqd)
              + f.fo)
        pd = self._helper.mass_matrix(qd) @ (w * w * (qd - q)
                                             + 2.0 * CONTROL_DAMPING * w * (dqd - v))
        return np.asarray(np.clip(ff + pd, -self._effort, self._effort))

    def peak_speed(self) -> FloatArray:
        """(J,) max |q̇_d| of the file [rad/s]."""
        return np.asarray(np.max(np.abs(self._trajectory.dq), axis=0))

    def describe(self) -> dict[str, Any]:
        out = self._trajectory.describe()
        out["controller"] = {
            "law": "tau = clip(ID_fixed_base(qd, dqd, ddqd) + friction(dqd) "
            "+ M(qd) (w^2 (qd - q) + 2 zeta w (dqd - dq)), -effort, effort)",
            "bandwidth_hz": CONTROL_BANDWIDTH_HZ, "damping": CONTROL_DAMPING,
            "effort_limit": self._effort.tolist(),
        }
        return out


def _file_drive(config: ScenarioConfig, names: tuple[str, ...], helper: Simulation,
                friction: JointFriction, urdf_text: str) -> _FileDrive:
    from legid.model import RobotModel

    if config.excitation_file is None:
        raise UsageError("excitation 'file' needs a trajectory file (--excitation FILE)")
    trajectory = exc.SampledTrajectory.from_file(str(config.excitation_file), names)
    if config.duration_s > trajectory.duration_s + 0.5 / config.joint_rate_hz:
        raise UsageError(
            f"{config.excitation_file} lasts {trajectory.duration_s:g} s, shorter than the "
            f"{config.duration_s:g} s asked; give --duration {trajectory.duration_s:g} or less"
        )
    pm = RobotModel.from_urdf(urdf_text).pinocchio_model
    effort = np.array([float(pm.effortLimit[pm.joints[pm.getJointId(j)].idx_v]) for j in names])
    return _FileDrive(trajectory, helper, friction,
                      np.where((effort > 0) & (effort < 1e10), effort, np.inf))


_Drive = _TorqueDrive | _TrajectoryDrive | _FileDrive


def _make_drive(
    config: ScenarioConfig, names: tuple[str, ...], helper: Simulation, rng: np.random.Generator,
    friction: JointFriction, urdf_text: str = "",
) -> _Drive:
    kind = config.excitation
    if kind == "file":
        return _file_drive(config, names, helper, friction, urdf_text)
    if kind == "auto":
        kind = "table2" if config.urdf is None else "fourier"
    if kind == "fourier":
        trajectory = exc.fourier_in_limits(helper.lower, helper.upper, rng)
        return _TrajectoryDrive(trajectory, helper, friction)
    if kind == "sinusoids":
        if not config.sinusoids:
            raise UsageError("--excitation sinusoids needs --sinusoids KEY=a,omega,b;...")
        source: exc.TorqueSinusoids | exc.TorqueMultisine = exc.sinusoids_by_suffix(
            names, exc.parse_sinusoids(config.sinusoids)
        )
    else:
        table2 = exc.sinusoids_by_suffix(names, exc.TABLE_II)
        source = table2 if kind == "table2" else exc.multisine_from_sinusoids(
            table2, rng, frequencies_hz=MULTISINE_FREQUENCIES_HZ
        )
    bias = source.torque(0.0)
    return _TorqueDrive(source, _equilibrium(helper, bias))


def _equilibrium(helper: Simulation, bias: FloatArray) -> FloatArray:
    """Posture q (J,) where gravity balances ``bias`` (Newton from q = 0, hanging legs)."""
    q = np.zeros_like(bias)
    eye = np.eye(q.size)
    for _ in range(50):
        residual = helper.gravity_torque(q) - bias
        if np.max(np.abs(residual)) < 1e-10:
            return q
        jac = np.column_stack(
            [(helper.gravity_torque(q + 1e-6 * e) - helper.gravity_torque(q - 1e-6 * e)) / 2e-6
             for e in eye]
        )
        try:
            q = q - np.linalg.solve(jac, residual)
        except np.linalg.LinAlgError as err:
            raise SimulationError(
                "no static equilibrium for the bias torques (singular gravity Jacobian); "
                "use --excitation fourier for this robot"
            ) from err
    raise SimulationError(
        "no static equilibrium for the bias torques after 50 Newton steps; the biases exceed "
        "what gravity can hold; use --excitation fourier or smaller biases"
    )


