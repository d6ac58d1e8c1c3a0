"""The ``trot`` run: the floating robot on flat ground, driven by
:class:`recorder.trot_control.TrotController`, simulated block by block with the ground's wrench
on every limb (``recorder.contacts``); a fall or a body touching the ground stops it.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid.errors import SimulationError
from legid.model import RobotModel
from recorder.blocks import JointFriction, StepBlock
from recorder.config import ScenarioConfig
from recorder.contacts import LimbContacts
from recorder.foot_contact import foot_contacts
from recorder.gait import parse_stand_pose
from recorder.sim import Simulation
from recorder.trot_control import TrotController

FloatArray = NDArray[np.float64]

GROUND_CLEARANCE_M = 0.001  # [m] the trot starts with the feet this high above the ground
FALLEN_HEIGHT_FRACTION = 0.6  # a trot whose base sinks below this share of its height fell


class TrotRun:
    """``trot``: the floating robot on flat ground, driven by :class:`TrotController`."""

    def __init__(
        self,
        config: ScenarioConfig,
        model: RobotModel,
        urdf_text: str,
        urdf_dir: Path | None,
        mesh_paths: Sequence[Path],
        n: int,
        dt: float,
        friction: JointFriction,
    ) -> None:
        self._config, self._model = config, model
        self._urdf = (urdf_text, urdf_dir, tuple(mesh_paths))
        self._n, self._dt, self._friction = n, dt, friction
        with Simulation(urdf_text, dt=dt, fixed_base=False, base_position=(0.0, 0.0, 10.0),
                        urdf_dir=urdf_dir, mesh_paths=mesh_paths) as probe:
            self.names = probe.joint_names
            mass = probe.total_mass()
            self.lower, self.upper = probe.lower, probe.upper
            probe.add_ground(lateral_friction=config.trot.foot_friction)
            contacts = foot_contacts(probe, model)
        f = friction
        stand = parse_stand_pose(config.stand_pose, self.names) if config.stand_pose else None
        scalar = (float(f.fv[0]), float(f.fc[0]), float(f.fo[0])) if len(f.fv) else (0.0,) * 3
        self._controller = TrotController(
            model, self.names, total_mass=mass, lower=self.lower, upper=self.upper, dt=dt,
            friction=scalar, parameters=config.trot, stand_pose=stand, contacts=contacts,
        )
        self.drive: dict[str, Any] = self._controller.describe()
        self.drive["contacts"] = (
            "ground wrench on every link of each limb, summed per limb, in the world frame, "
            "torque about the foot link origin; sample k is the contact during step k → k + 1"
            + (" (the mean over its sub-steps)" if friction.substeps > 1 else ""))
        self.commanded_speed: FloatArray | None = None

    def blocks(self, size: int) -> Iterator[StepBlock]:
        config, controller, (text, folder, paths) = self._config, self._controller, self._urdf
        n, dt, f = self._n, self._dt, self._friction
        explicit_fc = None if f.stiction else f.fc
        origin = np.array([0.0, 0.0, controller.height + GROUND_CLEARANCE_M])
        j = len(self.names)
        with Simulation(text, dt=dt / f.substeps, fixed_base=False, base_position=origin,
                        urdf_dir=folder, mesh_paths=paths) as sim:
            sim.add_ground(lateral_friction=config.trot.foot_friction)
            probe = LimbContacts(sim, self._model.limbs, 0)
            for foot in probe.force:
                for link in probe.links_of(foot):
                    sim.set_link_friction(link, config.trot.foot_friction)
            sim.reset_joints(controller.q_stand)
            if f.stiction:
                sim.set_coulomb(f.fc)
            q_prev, dq_prev = sim.joint_state()
            row_prev = sim.base_sample()
            for k0 in range(0, n, size):
                m = min(size, n - k0)
                q, dq, tau = np.empty((m + 1, j)), np.empty((m + 1, j)), np.empty((m, j))
                rows = np.empty((m + 1, 13))
                contacts = LimbContacts(sim, self._model.limbs, m)
                q[0], dq[0], rows[0] = q_prev, dq_prev, row_prev
                for i in range(m):
                    k = k0 + i
                    if not controller.due():  # the law is held: no base state needed
                        tau[i] = controller.hold(dq[i])
                    else:
                        position, rotation, velocity, omega = sim.base_link_state(rows[i])
                        if position[2] < FALLEN_HEIGHT_FRACTION * controller.height:
                            raise SimulationError(
                                f"the robot fell at t = {k * dt:.2f} s (base at "
                                f"{position[2]:.3f} m, standing height {controller.height:.3f} "
                                "m); try a slower --trot-speed, a longer --trot-period or "
                                "another --stand-pose"
                            )
                        tau[i] = controller.torque(k * dt, q[i], dq[i], position, rotation,
                                                   velocity, omega)
                    v = dq[i]
                    for s in range(f.substeps):
                        if s:
                            v = sim.joint_state()[1]
                        if explicit_fc is None:
                            sim.step(tau[i] - f.fv * v - f.fo)
                        else:
                            sim.step(tau[i] - f.fv * v - explicit_fc * np.sign(v) - f.fo)
                        contacts.record(i)  # summed over the sub-steps
                    q[i + 1], dq[i + 1] = sim.joint_state()
                    rows[i + 1] = sim.base_sample()
                touched = np.flatnonzero(np.abs(contacts.base_force).sum(axis=1) > 0.0)
                if touched.size:
                    raise SimulationError(
                        f"the robot's body touched the ground at t = {(k0 + touched[0]) * dt:.2f}"
                        " s (a contact on no limb, which no /contacts topic carries); try a "
                        "slower --trot-speed or a higher --stand-height"
                    )
                wrenches = contacts.wrenches()
                if f.substeps > 1:
                    wrenches = {foot: (force / f.substeps, torque / f.substeps)
                                for foot, (force, torque) in wrenches.items()}
                q_prev, dq_prev, row_prev = q[m], dq[m], rows[m]
                states = sim.base_states(rows)
                yield StepBlock(k0, q, dq, tau, states, states.position[:m].copy(),
                                states.world_from_base[:m].copy(), wrenches)

    def close(self) -> None:
        """Nothing to release (the simulation lives inside :meth:`blocks`)."""


__all__ = ["FALLEN_HEIGHT_FRACTION", "GROUND_CLEARANCE_M", "TrotRun"]
