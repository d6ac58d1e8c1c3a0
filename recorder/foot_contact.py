"""Where each leg touches the ground when its foot has no collision sphere: wheels and
collision meshes (issue 15 leftovers: Unitree's wheeled Go2-W and B2-W).

The trot controller models a leg's contact as a sphere (centre, radius) fixed to one link: the
contact point is its lowest point, centre − radius·up. A foot link with sphere collisions keeps
the lowest of them (``RobotModel.foot_sphere``); a foot link with other collision shapes
(solo12's meshes) its origin, the contact point ``legid-analyze`` assumes too
(``legid.contact_forces``; a sphere fitted to solo12's foot mesh, radius 1.9 cm, gave about
the same contact-force error from a hang identification, 5.6 % against 5.5 %, and a
different trot than the former recorder's).
Otherwise (a wheel, or a foot that collides with nothing) the contact comes from the shapes
PyBullet actually simulates (meshes included, and the stand-ins ``recorder.urdf_prep`` gives
links whose meshes were not found), at the zero pose with the legs hanging, each link's lowest
point as the ground would touch it (PyBullet's closest point to a ground plane, its collision
margin included) and its bounding box:

- the *contact link* is the lowest-reaching link carried by the leg's last two joints (the foot
  and the shank with their fixed children), e.g. the wheel ``FL_foot`` of Go2-W (its mesh, or the
  stand-in cylinder sized from its inertia when the mesh is not found);
- a **wheel**, the foot link turned by a continuous joint, is a sphere centred on its axis (the
  foot frame origin) with the wheel's radius (origin height − lowest point): its lowest point
  does not move as it turns; the controller holds it at its standing angle (its torque carries
  the stance force's moment, the wheel does not roll: the trot plans no wheel speed);
- any other link is a sphere under its box's centre, resting at its lowest point's height,
  with half its box's height as radius when the box is as long as it is high (round in the
  sagittal plane within :data:`ROUND_TOLERANCE`), else a point.

A leg whose last two joints carry no collision shape (meshes not found, and no mass to size a
stand-in from) cannot stand: a one-line error says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.errors import SimulationError
from legid.model import RobotModel
from recorder.sim import Simulation

FloatArray = NDArray[np.float64]

ROUND_TOLERANCE = 0.1  # [-] relative difference of a box's length and height to count as round

__all__ = ["FootContact", "foot_contacts"]


@dataclass(frozen=True)
class FootContact:
    """A leg's contact sphere.

    Attributes:
        link: the URDF link it is fixed to. center: (3,) its centre in that link's frame [m].
        radius: [m]. wheel: the name of the continuous joint that turns it about its centre
            (held still by the controller), or None.
    """

    link: str
    center: FloatArray
    radius: float
    wheel: str | None = None


def foot_contacts(sim: Simulation, model: RobotModel) -> dict[str, FootContact]:
    """Limb name -> contact sphere for every limb whose foot is a wheel or has no collision
    shape (the others keep ``RobotModel.foot_sphere``); ``sim`` holds the robot at the zero
    pose, level, above the ground of ``Simulation.add_ground``.

    Raises:
        SimulationError: a leg's last two joints carry no collision shape.
    """
    index = sim.link_names()
    parents = sim.link_parents()
    name_of = {i: name for name, i in index.items()}
    out: dict[str, FootContact] = {}
    for limb in model.limbs:
        if model.foot_sphere(limb.name).radius > 0.0:
            continue
        own = sim.collision_box(index[limb.foot]) is not None
        if own and _joint_of(model, limb.joints, limb.links, limb.foot) is None:
            continue  # a foot with its own shape keeps its origin, as the analyzer models it
        carried = _carried(parents, [index[link] for link in limb.links[-2:]])
        boxes = {i: box for i in carried if (box := sim.collision_box(i)) is not None}
        if not boxes:
            raise SimulationError(
                f"leg {limb.name}: none of the links moved by its last two joints collides "
                "with anything (their collision meshes were not found?); the trot needs feet: "
                "add the mesh folder with --mesh-path or ROS_PACKAGE_PATH"
            )
        lowest = min(boxes, key=lambda i: boxes[i][2][2])
        low, high, bottom = boxes[lowest]
        position, rotation = sim.link_pose(lowest)
        link = name_of[lowest]
        joint = _joint_of(model, limb.joints, limb.links, link)
        if link == limb.foot and joint is not None:
            radius = float(position[2] - bottom[2])
            out[limb.name] = FootContact(link, np.zeros(3), radius, joint)
            continue
        extent = high - low
        round_box = abs(extent[0] - extent[2]) <= ROUND_TOLERANCE * max(extent[2], 1e-9)
        radius = 0.5 * float(extent[2]) if round_box else 0.0
        # the box's centre across (a flat bottom's closest point is any of its points) and
        # the lowest point's height, which the margin of the contacts includes
        centre = np.array([0.5 * (low[0] + high[0]), 0.5 * (low[1] + high[1]), bottom[2] + radius])
        out[limb.name] = FootContact(link, rotation.T @ (centre - position), radius)
    return out


def _carried(parents: dict[int, int], tops: Sequence[int]) -> list[int]:
    """The PyBullet links whose chain of parents reaches one of ``tops`` (tops included)."""
    out = []
    for i in parents:
        walk = i
        while walk != -1 and walk not in tops:
            walk = parents[walk]
        if walk != -1:
            out.append(i)
    return out


def _joint_of(
    model: RobotModel, joints: Sequence[str], links: Sequence[str], link: str
) -> str | None:
    """The continuous joint whose child is ``link`` (the limb's), else None."""
    pm = model.pinocchio_model
    for joint, child in zip(joints, links, strict=True):
        if child == link and pm.joints[pm.getJointId(joint)].nq == 2:
            return joint
    return None
