"""Contact truth per limb: the ground's wrench on every link of a limb, summed per limb.

A leg touches the ground with its foot, but also with its shank (HyQ's lower-leg cylinders,
a knee on a steep step): the truth in ``/contacts/<foot>`` is the ground's wrench on *all* the
links a limb's joints move (the chain from its first joint down, fixed children included),
summed, with the force in the world frame and the torque about the foot link's URDF frame
origin. One PyBullet query per step (robot against ground) serves every limb.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from legid.errors import SimulationError
from legid.model import Limb
from recorder.sim import Simulation

FloatArray = NDArray[np.float64]


def limb_links(
    limbs: Sequence[Limb], link_index: Mapping[str, int], parents: Mapping[int, int]
) -> dict[int, str]:
    """PyBullet link index -> the foot of the limb it belongs to.

    A link belongs to a limb when the limb's first joint moves it: its chain of parents reaches
    the child link of that joint. Links only the base carries are in no limb.

    Args:
        limbs: the robot's limbs (``RobotModel.limbs``).
        link_index: URDF link name -> PyBullet link index (``Simulation.link_names``).
        parents: PyBullet link index -> parent index, -1 for the base
            (``Simulation.link_parents``).
    """
    roots = {}
    for limb in limbs:
        if limb.links[0] not in link_index:
            raise SimulationError(
                f"limb {limb.name}'s first link {limb.links[0]!r} is not a PyBullet link; "
                "expected every limb joint to be a URDF joint"
            )
        roots[link_index[limb.links[0]]] = limb.foot
    owner: dict[int, str] = {}
    for index in parents:
        walk = index
        while walk != -1 and walk not in roots:
            walk = parents[walk]
        if walk != -1:
            owner[index] = roots[walk]
    return owner


class LimbContacts:
    """Per-step ground wrench of each limb, written into (N, 3) force and torque arrays.

    Args:
        sim: the simulation, with its ground added.
        limbs: the robot's limbs; their feet name the outputs.
        n: number of steps to store.
    """

    def __init__(self, sim: Simulation, limbs: Sequence[Limb], n: int) -> None:
        links = sim.link_names()
        missing = [limb.foot for limb in limbs if limb.foot not in links]
        if missing:
            raise SimulationError(
                f"foot link(s) {missing} are not PyBullet links (merged fixed links?); expected "
                "each limb's foot to be a URDF link below a joint"
            )
        self._sim = sim
        self._owner = limb_links(limbs, links, sim.link_parents())
        self._foot_link = {limb.foot: links[limb.foot] for limb in limbs}
        self.force = {limb.foot: np.zeros((n, 3)) for limb in limbs}
        self.torque = {limb.foot: np.zeros((n, 3)) for limb in limbs}
        self.base_force = np.zeros((n, 3))  # ground force on links of no limb (the body) [N]

    def links_of(self, foot: str) -> list[int]:
        """PyBullet link indices whose contacts count for ``foot``."""
        return sorted(i for i, f in self._owner.items() if f == foot)

    def record(self, k: int) -> None:
        """Store the contacts of the last step as sample ``k``.

        Each contact point c gives ``F = c[9] n + c[10] t1 + c[12] t2`` on the robot at the
        point ``c[5]`` (``n = c[7]``, the ground's normal towards the robot, ``t1 = c[11]``,
        ``t2 = c[13]``; the momentum balance of a trot holds with the friction terms added,
        ``tests/test_trot.py``); the torque is taken about the foot link's origin.
        """
        points = self._sim.ground_contacts()
        if not points:
            return
        origins: dict[str, tuple[float, float, float]] = {}
        for c in points:  # plain floats: a handful of points per step, numpy would cost more
            (n0, n1, n2), (a0, a1, a2), (b0, b1, b2) = c[7], c[11], c[13]
            fn, f1, f2 = c[9], c[10], c[12]
            fx = fn * n0 + f1 * a0 + f2 * b0
            fy = fn * n1 + f1 * a1 + f2 * b1
            fz = fn * n2 + f1 * a2 + f2 * b2
            foot = self._owner.get(int(c[3]))
            if foot is None:
                self.base_force[k] += (fx, fy, fz)
                continue
            origin = origins.get(foot)
            if origin is None:
                origin = origins[foot] = self._sim.link_position(self._foot_link[foot])
            rx, ry, rz = c[5][0] - origin[0], c[5][1] - origin[1], c[5][2] - origin[2]
            self.force[foot][k] += (fx, fy, fz)
            self.torque[foot][k] += (ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx)

    def wrenches(self) -> dict[str, tuple[FloatArray, FloatArray]]:
        """Foot -> ((N, 3) force [N], (N, 3) torque [N·m]), world frame."""
        return {foot: (self.force[foot], self.torque[foot]) for foot in self.force}


__all__ = ["LimbContacts", "limb_links"]
