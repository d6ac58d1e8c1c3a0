"""PyBullet behind a small interface; the only module of the project that imports pybullet.

The physics conventions the analyzer relies on are enforced here:

- one ``step()`` is one semi-implicit Euler step of ``dt``: ``v[k+1] = v[k] + dt·a[k]`` with
  ``a[k]`` the forward dynamics at ``(q[k], v[k], τ[k])``, then ``q[k+1] = q[k] + dt·v[k+1]``;
- PyBullet's own link and joint damping are 0 and the default velocity motors are disabled, so
  the only joint torques are the ones given to :meth:`Simulation.step`;
- base states are reported for the URDF base *link* frame, not PyBullet's centre-of-mass /
  principal-axes frame (see ``shared/field-notes.md``).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid.errors import ModelError, SimulationError
from legid.schema import STANDARD_GRAVITY
from recorder.rotations import matrix_to_quat_xyzw, quat_multiply, quat_to_matrix
from recorder.urdf_prep import strip_unresolved_meshes

FloatArray = NDArray[np.float64]

GRAVITY = STANDARD_GRAVITY  # [m/s²] along -z of the world, the analyzer's constant
PIN_ERP = 0.8  # error reduction of the base constraint (PyBullet's default 0.2 lags)
PIN_SOLVER_ITERATIONS = 100  # constraint solver iterations per step (default 50)


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout and stderr (pybullet prints its build time and URDF warnings)."""
    saved: list[tuple[int, int]] = []
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, ValueError):
            stream.flush()
    try:
        for fd in (1, 2):
            saved.append((fd, os.dup(fd)))
    except OSError:  # no such descriptor: nothing to silence
        pass
    with open(os.devnull, "w") as devnull:
        for fd, _ in saved:
            os.dup2(devnull.fileno(), fd)
        try:
            yield
        finally:
            for fd, copy in saved:
                os.dup2(copy, fd)
                os.close(copy)


with _quiet_stdout():
    import pybullet as pb


@dataclass(frozen=True)
class BaseState:
    """Pose and velocity of the URDF base link frame in the world, one row per sample.

    Attributes:
        position: (N, 3) origin of the link frame [m].
        rotation_xyzw: (N, 4) world_from_base quaternions.
        world_from_base: (N, 3, 3) rotation matrices.
        linear_velocity: (N, 3) velocity of the link origin [m/s].
        angular_velocity: (N, 3) [rad/s].
        com_position: (N, 3) the base body's centre of mass [m].
        com_velocity: (N, 3) its velocity [m/s], the quantity PyBullet integrates.
    """

    position: FloatArray
    rotation_xyzw: FloatArray
    world_from_base: FloatArray
    linear_velocity: FloatArray
    angular_velocity: FloatArray
    com_position: FloatArray
    com_velocity: FloatArray


class Simulation:
    """One robot in its own headless PyBullet world.

    Args:
        urdf_text: the robot description (meshes not needed).
        dt: step [s].
        fixed_base: weld the base link to the world (``hang``); otherwise it floats.
        base_position: (3,) initial position of the base link origin [m].
        base_rotation_xyzw: (4,) initial world_from_base quaternion.
        urdf_dir: folder to resolve relative mesh paths against (they are dropped if missing).
        mesh_paths: extra mesh search roots (``recorder.urdf_prep``).
    """

    def __init__(
        self,
        urdf_text: str,
        *,
        dt: float,
        fixed_base: bool,
        base_position: Sequence[float] | FloatArray = (0.0, 0.0, 1.5),
        base_rotation_xyzw: Sequence[float] | FloatArray = (0.0, 0.0, 0.0, 1.0),
        urdf_dir: Path | None = None,
        mesh_paths: Sequence[Path] = (),
    ) -> None:
        if not dt > 0.0:
            raise SimulationError(f"time step must be > 0 s, got {dt}; pass a positive rate")
        self.dt = float(dt)
        self._client = pb.connect(pb.DIRECT)
        if self._client < 0:
            raise SimulationError(
                "cannot start a PyBullet DIRECT client; check the pybullet install"
            )
        self._pin: int | None = None
        self._ground: int | None = None
        text = strip_unresolved_meshes(urdf_text, urdf_dir, mesh_paths)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "robot.urdf"
            path.write_text(text, encoding="utf-8")
            try:
                with _quiet_stdout():
                    self._robot = pb.loadURDF(
                        str(path),
                        basePosition=list(base_position),
                        baseOrientation=list(base_rotation_xyzw),
                        useFixedBase=fixed_base,
                        flags=pb.URDF_USE_INERTIA_FROM_FILE,
                        physicsClientId=self._client,
                    )
            except pb.error as err:
                self.close()
                raise ModelError(
                    f"PyBullet cannot load the URDF ({err}); check its links and joints"
                ) from err
        pb.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=self._client)
        pb.setTimeStep(self.dt, physicsClientId=self._client)
        pb.setPhysicsEngineParameter(numSubSteps=0, physicsClientId=self._client)
        self._setup_joints()
        info = pb.getDynamicsInfo(self._robot, -1, physicsClientId=self._client)
        self._com_in_base = np.array(info[3], dtype=np.float64)
        self._inertial_rot = quat_to_matrix(np.array(info[4], dtype=np.float64))

    def _setup_joints(self) -> None:
        client, robot = self._client, self._robot
        names: list[str] = []
        indices: list[int] = []
        lower: list[float] = []
        upper: list[float] = []
        for index in range(pb.getNumJoints(robot, physicsClientId=client)):
            info = pb.getJointInfo(robot, index, physicsClientId=client)
            pb.changeDynamics(
                robot, index, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                physicsClientId=client,
            )
            if info[2] in (pb.JOINT_REVOLUTE, pb.JOINT_PRISMATIC):
                names.append(info[1].decode())
                indices.append(index)
                lower.append(float(info[8]))
                upper.append(float(info[9]))
        pb.changeDynamics(robot, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
        self.joint_names: tuple[str, ...] = tuple(names)
        self._indices = indices
        self.lower = np.array(lower, dtype=np.float64)
        self.upper = np.array(upper, dtype=np.float64)
        if indices:
            pb.setJointMotorControlArray(
                robot, indices, pb.VELOCITY_CONTROL, forces=[0.0] * len(indices),
                physicsClientId=client,
            )

    def link_names(self) -> dict[str, int]:
        """Child link name -> PyBullet link index, for every joint."""
        out = {}
        for index in range(pb.getNumJoints(self._robot, physicsClientId=self._client)):
            info = pb.getJointInfo(self._robot, index, physicsClientId=self._client)
            out[info[12].decode()] = index
        return out

    def reset_joints(self, position: FloatArray, velocity: FloatArray | None = None) -> None:
        """Set joint positions (J,) [rad] and velocities (J,) [rad/s] in ``joint_names`` order."""
        velocity = np.zeros_like(position) if velocity is None else velocity
        for index, q, v in zip(self._indices, position, velocity, strict=True):
            pb.resetJointState(
                self._robot, index, float(q), float(v), physicsClientId=self._client
            )

    def joint_state(self) -> tuple[FloatArray, FloatArray]:
        """(J,) positions [rad] and (J,) velocities [rad/s]."""
        states = pb.getJointStates(self._robot, self._indices, physicsClientId=self._client)
        q = np.array([s[0] for s in states], dtype=np.float64)
        v = np.array([s[1] for s in states], dtype=np.float64)
        return q, v

    def set_coulomb(self, fc: FloatArray) -> None:
        """Coulomb friction with stiction, (J,) [N·m]: a velocity motor with target 0 whose
        force is bounded by ``fc`` per joint, solved with the contacts (a joint at rest sticks
        while |other torques| ≤ fc; sliding, it opposes the velocity with exactly fc)."""
        self._coulomb = np.asarray(fc, dtype=np.float64).copy()
        if self._indices:
            pb.setJointMotorControlArray(
                self._robot, self._indices, pb.VELOCITY_CONTROL,
                targetVelocities=[0.0] * len(self._indices), forces=self._coulomb.tolist(),
                physicsClientId=self._client,
            )

    def motor_friction(self) -> FloatArray:
        """(J,) torque [N·m] the Coulomb motors of :meth:`set_coulomb` applied in the last step."""
        states = pb.getJointStates(self._robot, self._indices, physicsClientId=self._client)
        return np.array([s[3] for s in states], dtype=np.float64)

    def step(self, torque: FloatArray) -> None:
        """Apply the net joint torques (J,) [N·m] for one step and advance by ``dt``."""
        pb.setJointMotorControlArray(
            self._robot, self._indices, pb.TORQUE_CONTROL, forces=torque.tolist(),
            physicsClientId=self._client,
        )
        pb.stepSimulation(physicsClientId=self._client)

    def advance(
        self, torque: FloatArray, velocity: FloatArray, fv: FloatArray, fo: FloatArray,
        fc: FloatArray | None, substeps: int,
        before_step: Callable[[int], None] | None = None,
    ) -> None:
        """One sample: ``substeps`` steps of ``dt / substeps`` under the motor torque (J,) [N·m]
        held, viscous ``fv`` and offset ``fo`` friction re-evaluated at every step, explicit
        Coulomb ``fc·sgn(q̇)`` when ``fc`` is given (else the motors of :meth:`set_coulomb`).
        ``velocity`` is q̇ at the sample (the first step's); ``before_step(i)`` runs before step
        i (e.g. to move a constraint)."""
        v = velocity
        for i in range(substeps):
            if i:
                v = self.joint_state()[1]
            if before_step is not None:
                before_step(i)
            if fc is None:
                self.step(torque - fv * v - fo)
            else:  # the order of the terms of the former explicit model (same bytes)
                self.step(torque - fv * v - fc * np.sign(v) - fo)

    def gravity_torque(self, position: FloatArray) -> FloatArray:
        """(J,) joint torques [N·m] that hold a fixed-base robot still at ``position`` (J,)."""
        zeros = np.zeros_like(position)
        return self.inverse_dynamics(position, zeros, zeros)

    def inverse_dynamics(
        self, position: FloatArray, velocity: FloatArray, acceleration: FloatArray
    ) -> FloatArray:
        """(J,) joint torques [N·m] of a fixed-base robot (no friction) at the given (J,) state."""
        try:
            tau = pb.calculateInverseDynamics(
                self._robot, position.tolist(), velocity.tolist(), acceleration.tolist(),
                physicsClientId=self._client,
            )
        except pb.error as err:
            raise SimulationError(
                f"PyBullet inverse dynamics failed ({err}); it needs a fixed-base robot"
            ) from err
        return np.array(tau, dtype=np.float64)

    def mass_matrix(self, position: FloatArray) -> FloatArray:
        """(J, J) joint-space mass matrix [kg·m²] of a fixed-base robot at ``position``."""
        m = pb.calculateMassMatrix(self._robot, position.tolist(), physicsClientId=self._client)
        return np.array(m, dtype=np.float64)

    def base_sample(self) -> tuple[float, ...]:
        """PyBullet's raw base state, 13 numbers: COM position, inertial-frame quaternion
        (x, y, z, w), COM velocity, angular velocity; convert rows with :meth:`base_states`."""
        p_com, q_in = pb.getBasePositionAndOrientation(self._robot, physicsClientId=self._client)
        v_com, omega = pb.getBaseVelocity(self._robot, physicsClientId=self._client)
        return (*p_com, *q_in, *v_com, *omega)

    def base_states(self, samples: FloatArray) -> BaseState:
        """The URDF base link's states from (N, 13) :meth:`base_sample` rows (vectorized)."""
        p_com = samples[:, 0:3]
        q_inertial = samples[:, 3:7]
        v_com = samples[:, 7:10]
        w = samples[:, 10:13]
        # R_link = R_inertial · R_localᵀ, i.e. q_link = q_inertial ⊗ q_local⁻¹.
        q_local_inv = matrix_to_quat_xyzw(self._inertial_rot.T)
        q_link = quat_multiply(q_inertial, np.broadcast_to(q_local_inv, q_inertial.shape))
        q_link /= np.linalg.norm(q_link, axis=1, keepdims=True)
        q_link *= np.where(q_link[:, 3:4] < 0, -1.0, 1.0)
        rot = quat_to_matrix(q_link)
        position = p_com - rot @ self._com_in_base
        velocity = v_com + np.cross(w, position - p_com)
        return BaseState(position, q_link, rot, velocity, w, p_com, v_com)

    def pin_base(self, position: FloatArray, world_from_base: FloatArray, max_force: float) -> None:
        """Hold the base link at a pose with a fixed constraint; move it with :meth:`move_pin`."""
        # The constraint's parent frame is given in PyBullet's inertial frame of the base.
        origin_in_inertial = self._inertial_rot.T @ (-self._com_in_base)
        self._pin = pb.createConstraint(
            self._robot, -1, -1, -1, pb.JOINT_FIXED, [0.0, 0.0, 0.0],
            parentFramePosition=origin_in_inertial.tolist(),
            childFramePosition=position.tolist(),
            parentFrameOrientation=matrix_to_quat_xyzw(self._inertial_rot.T).tolist(),
            childFrameOrientation=matrix_to_quat_xyzw(world_from_base).tolist(),
            physicsClientId=self._client,
        )
        pb.changeConstraint(self._pin, maxForce=max_force, physicsClientId=self._client)
        # A stiff solve: tracking error 0.08 mm instead of 1.3 mm (docs/recorder.md).
        pb.setPhysicsEngineParameter(
            erp=PIN_ERP, numSolverIterations=PIN_SOLVER_ITERATIONS, physicsClientId=self._client
        )

    def move_pin(self, position: FloatArray, world_from_base: FloatArray, max_force: float) -> None:
        """Move the target of the base constraint (call :meth:`pin_base` first)."""
        if self._pin is None:
            raise SimulationError("move_pin called before pin_base; pin the base first")
        pb.changeConstraint(
            self._pin, jointChildPivot=position.tolist(),
            jointChildFrameOrientation=matrix_to_quat_xyzw(world_from_base).tolist(),
            maxForce=max_force, physicsClientId=self._client,
        )

    def add_ground(self, *, lateral_friction: float) -> None:
        """Add a static ground plane z = 0 (normal +z) with the given friction coefficient [-]."""
        client = self._client
        shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
        self._ground = pb.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=shape, physicsClientId=client
        )
        pb.changeDynamics(
            self._ground, -1, lateralFriction=lateral_friction, restitution=0.0,
            physicsClientId=client,
        )

    def set_link_friction(self, link_index: int, lateral_friction: float) -> None:
        """Set the lateral friction coefficient [-] of one link's collision shapes."""
        pb.changeDynamics(
            self._robot, link_index, lateralFriction=lateral_friction, restitution=0.0,
            physicsClientId=self._client,
        )

    def total_mass(self) -> float:
        """Mass of the whole robot [kg] as PyBullet simulates it."""
        return self.moving_mass(first=-1)

    def moving_mass(self, first: int = 0) -> float:
        """Mass [kg] of the links below a joint (the base excluded; ``first`` = −1 includes it)."""
        client, robot = self._client, self._robot
        links = range(first, pb.getNumJoints(robot, physicsClientId=client))
        return float(sum(pb.getDynamicsInfo(robot, i, physicsClientId=client)[0] for i in links))

    def contact_wrench(self, link_index: int) -> tuple[FloatArray, FloatArray]:
        """The ground's wrench on one link during the last step, in the world frame.

        Every contact point c of the link gives ``F = c[9] n + c[10] t1 + c[12] t2`` (``n =
        c[7]``, the ground's normal towards the robot, ``t1 = c[11]``, ``t2 = c[13]``; a trot's
        momentum balance holds with the friction terms added, ``tests/test_trot.py``). Returns
        the force (3,) [N] and the torque (3,) [N·m] about the link's URDF frame origin.
        """
        client = self._client
        force, torque = np.zeros(3), np.zeros(3)
        points = pb.getContactPoints(bodyA=self._robot, linkIndexA=link_index,
                                     physicsClientId=client)
        if not points:
            return force, torque
        origin = np.array(pb.getLinkState(self._robot, link_index, physicsClientId=client)[4])
        for c in points:
            f = (c[9] * np.asarray(c[7]) + c[10] * np.asarray(c[11])
                 + c[12] * np.asarray(c[13]))
            force += f
            torque += np.cross(np.asarray(c[5]) - origin, f)
        return force, torque

    def base_link_state(
        self, sample: Sequence[float]
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """One :meth:`base_sample` row as the URDF base link's position (3,) [m],
        world_from_base (3, 3), origin velocity (3,) [m/s] and angular velocity (3,) [rad/s]
        (what :meth:`base_states` computes, for one row without its vectorization overhead)."""
        p_com = np.array(sample[0:3])
        r_inertial = np.array(pb.getMatrixFromQuaternion(sample[3:7])).reshape(3, 3)
        rot = r_inertial @ self._inertial_rot.T
        arm = rot @ self._com_in_base
        w = np.array(sample[10:13])
        velocity = np.array(sample[7:10]) - _cross(w, arm)
        return p_com - arm, rot, velocity, w

    def link_parents(self) -> dict[int, int]:
        """PyBullet link index -> its parent link index (-1: the base), for every joint."""
        client, robot = self._client, self._robot
        return {
            index: int(pb.getJointInfo(robot, index, physicsClientId=client)[16])
            for index in range(pb.getNumJoints(robot, physicsClientId=client))
        }

    def link_pose(self, link_index: int) -> tuple[FloatArray, FloatArray]:
        """(3,) world position [m] and (3, 3) world_from_link rotation of a link's URDF frame
        (after the last step or reset)."""
        state = pb.getLinkState(self._robot, link_index, physicsClientId=self._client)
        rot = np.array(pb.getMatrixFromQuaternion(state[5]), dtype=np.float64).reshape(3, 3)
        return np.array(state[4], dtype=np.float64), rot

    def collision_box(self, link_index: int) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """World (3,) lower and upper corners [m] of a link's collision bounding box (with
        PyBullet's margin) and its (3,) point nearest the ground of :meth:`add_ground` (its
        lowest point as contacts see it), None for a link without collision shapes."""
        client, robot = self._client, self._robot
        if not pb.getCollisionShapeData(robot, link_index, physicsClientId=client):
            return None
        low, high = pb.getAABB(robot, link_index, physicsClientId=client)
        near = pb.getClosestPoints(robot, self._ground, 1e3, linkIndexA=link_index,
                                   physicsClientId=client)
        lowest = min(near, key=lambda c: c[8])[5] if near else (*low[:2], low[2])
        return (np.array(low, dtype=np.float64), np.array(high, dtype=np.float64),
                np.array(lowest, dtype=np.float64))

    def link_position(self, link_index: int) -> tuple[float, float, float]:
        """World position [m] of a link's URDF frame (after the last step or reset)."""
        x, y, z = pb.getLinkState(self._robot, link_index, physicsClientId=self._client)[4]
        return x, y, z

    def ground_contacts(self) -> tuple[tuple[Any, ...], ...]:
        """PyBullet's contact points between the robot (body A) and the ground of
        :meth:`add_ground` during the last step (empty without a ground)."""
        if self._ground is None:
            return ()
        return tuple(pb.getContactPoints(
            bodyA=self._robot, bodyB=self._ground, physicsClientId=self._client
        ))

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if self._client >= 0:
            with contextlib.suppress(pb.error):
                pb.disconnect(physicsClientId=self._client)
            self._client = -1

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """a × b of two (3,) vectors (numpy's cross costs ~10 µs per call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])
