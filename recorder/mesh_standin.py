"""A primitive collision shape that stands in for a link whose collision meshes were not found.

Without it the link collides with nothing: B2-W's shanks and wheels, whose only collision
shapes are meshes, left its legs without any contact. The stand-in, in this order:

1. the link's own ``<visual>`` primitives (box, cylinder, sphere), when it has some;
2. a **wheel** (the link turned by a continuous joint): the solid cylinder of the link's mass
   and moments about the joint axis a, centred where the axis passes the centre of mass:
   I_a = m r²/2 and I_⊥ = m(3r² + h²)/12 give r = √(2 I_a/m), h = √(12 I_⊥/m − 3r²)
   (I_⊥ the mean moment about axes ⊥ a; the triangle inequality keeps h² ≥ 0);
3. a **leaf** link whose principal moments are within :data:`ROUND_RATIO` of each other (a
   foot): the solid sphere of the same trace, tr I = 6 m r²/5, at the centre of mass;
4. a **limb link** (a parent joint, at most one movable child joint, its centre of mass within
   half the segment's length of the segment): a solid cylinder from its origin to its
   farthest child joint origin d, radius from the moment about that axis u = d/|d|,
   r = √(2 uᵀI_c u/m). The inertia-equivalent box of such a link reaches past its children
   (mass is not uniform along a leg: B2-W's calf box ends 0.14 m below the wheel axis, solo12's
   lower leg 3.7 cm below the foot), so the robot would stand on its shanks; the segment ends
   where the next link starts (B2-W's calf cylinder, r 5.3 cm, at the wheel axis; the mesh
   6.7 cm below it);
5. any other link (the root, a long leaf): the box of the same mass and principal moments at
   the centre of mass in its principal axes, side² = 6(I_j + I_k − I_i)/m.

A flat shape's thinnest side (a disc wheel's width) is kept at least :data:`MIN_SHARE` of its
largest.
A link without mass or moments gets no stand-in. The sizes are estimates from the inertia: a
wheel whose mass sits in its rim comes out smaller than it is (Go2-W's wheel: r = 6.8 cm for an
8.6 cm mesh), a solid one about right (B2-W's: 12.0 cm for 11.2 cm).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from recorder.rotations import rpy_to_matrix

FloatArray = NDArray[np.float64]

__all__ = ["ROUND_RATIO", "LinkJoints", "StandIn", "link_joints", "stand_in"]

ROUND_RATIO = 2.0  # [-] largest / smallest principal moment of a leaf that is taken as round
MIN_SHARE = 0.1  # [-] a side (or a wheel's width) at least this share of the largest one
MIN_SEGMENT_M = 1e-3  # [m] a shorter segment to the children is no segment
_PRIMITIVES = ("box", "cylinder", "sphere")


@dataclass(frozen=True)
class StandIn:
    """Collision elements for a link, and a description of them for the warning.

    Attributes:
        collisions: ``<collision>`` elements to add to the link.
        description: e.g. ``"a cylinder (r 0.120 m, length 0.051 m) about the wheel's axis
            from its inertia"``.
    """

    collisions: tuple[ET.Element, ...]
    description: str


@dataclass(frozen=True)
class LinkJoints:
    """A link's parent joint (None for the root) and child joints (URDF elements)."""

    parent: ET.Element | None
    children: tuple[ET.Element, ...]


def link_joints(root: ET.Element) -> dict[str, LinkJoints]:
    """Link name -> its parent joint and child joints in the URDF ``root``."""
    parent: dict[str, ET.Element] = {}
    children: dict[str, list[ET.Element]] = {}
    for joint in root.findall("joint"):
        child, par = joint.find("child"), joint.find("parent")
        if child is not None:
            parent[child.get("link", "")] = joint
        if par is not None:
            children.setdefault(par.get("link", ""), []).append(joint)
    names = {link.get("name", "") for link in root.findall("link")}
    return {n: LinkJoints(parent.get(n), tuple(children.get(n, ()))) for n in names}


def stand_in(link: ET.Element, joints: LinkJoints) -> StandIn | None:
    """The stand-in collision shapes of ``link`` (rules in the module docstring), or None when
    it has no visual primitive and no mass or moments to size one from (or a number in its
    inertial or joints is malformed: the model's own checks report that)."""
    try:
        return _stand_in(link, joints)
    except ValueError:
        return None


def _stand_in(link: ET.Element, joints: LinkJoints) -> StandIn | None:
    visual = _visual_primitives(link)
    if visual is not None:
        return visual
    inertial = _inertial(link)
    if inertial is None:
        return None
    mass, com, inertia = inertial
    parent = joints.parent
    if parent is not None and parent.get("type") == "continuous":
        return _wheel(mass, com, inertia, _vector(parent.find("axis"), "xyz", "1 0 0"))
    moments = np.linalg.eigvalsh(inertia)
    if not joints.children and moments[2] <= ROUND_RATIO * moments[0]:
        r = float(np.sqrt(5.0 * np.trace(inertia) / (6.0 * mass)))
        return StandIn((_collision(com, np.eye(3), "sphere", radius=r),),
                       f"a sphere (r {r:.3f} m) at its centre of mass, from its inertia")
    segment = _segment(joints, com)
    if segment is not None:
        end, joint = segment
        length = float(np.linalg.norm(end))
        u = end / length
        r = float(np.sqrt(2.0 * float(u @ inertia @ u) / mass))
        if r > 0.0:
            return StandIn(
                (_collision(end / 2.0, _z_to(u), "cylinder", radius=r, length=length),),
                f"a cylinder (r {r:.3f} m, length {length:.3f} m) from its origin to joint "
                f"{joint}, radius from its inertia")
    return _box(mass, com, inertia)


def _segment(joints: LinkJoints, com: FloatArray) -> tuple[FloatArray, str] | None:
    """The end (3,) [m] and joint name of a limb link's segment: it has a parent, at most one
    movable child joint, its farthest child joint origin at least :data:`MIN_SEGMENT_M` away,
    and its centre of mass within half the segment's length of it; else None."""
    movable = [j for j in joints.children if j.get("type", "fixed") != "fixed"]
    if joints.parent is None or not joints.children or len(movable) > 1:
        return None
    ends = [_vector(j.find("origin"), "xyz", "0 0 0") for j in joints.children]
    far = max(range(len(ends)), key=lambda i: float(np.linalg.norm(ends[i])))
    end = ends[far]
    length = float(np.linalg.norm(end))
    if length < MIN_SEGMENT_M:
        return None
    nearest = np.clip(float(com @ end) / length**2, 0.0, 1.0) * end
    if np.linalg.norm(com - nearest) > 0.5 * length:
        return None
    return end, joints.children[far].get("name", "?")


def _wheel(mass: float, com: FloatArray, inertia: FloatArray, axis: FloatArray) -> StandIn | None:
    norm = float(np.linalg.norm(axis))
    if norm == 0.0:
        return None
    a = axis / norm
    i_axis = float(a @ inertia @ a)
    i_perp = 0.5 * (float(np.trace(inertia)) - i_axis)
    if i_axis <= 0.0:
        return None
    r = float(np.sqrt(2.0 * i_axis / mass))
    h = float(np.sqrt(max(12.0 * i_perp / mass - 3.0 * r * r, 0.0)))
    h = max(h, MIN_SHARE * r)
    centre = float(com @ a) * a  # on the axle: the wheel turns about it
    return StandIn((_collision(centre, _z_to(a), "cylinder", radius=r, length=h),),
                   f"a cylinder (r {r:.3f} m, length {h:.3f} m) about the wheel's axis, from "
                   "its inertia")


def _box(mass: float, com: FloatArray, inertia: FloatArray) -> StandIn | None:
    moments, axes = np.linalg.eigh(inertia)
    if moments[2] <= 0.0:
        return None
    squares = 6.0 * (np.sum(moments) - 2.0 * moments) / mass
    sides = np.sqrt(np.maximum(squares, 0.0))
    sides = np.maximum(sides, MIN_SHARE * float(np.max(sides)))
    if np.linalg.det(axes) < 0.0:
        axes[:, 2] = -axes[:, 2]
    size = " ".join(repr(float(s)) for s in sides)
    text = "×".join(f"{s:.3f}" for s in sides)
    return StandIn((_collision(com, axes, "box", size=size),),
                   f"a box ({text} m) at its centre of mass and principal axes, from its inertia")


def _visual_primitives(link: ET.Element) -> StandIn | None:
    out: list[ET.Element] = []
    names: list[str] = []
    for visual in link.findall("visual"):
        geometry = visual.find("geometry")
        shape = None if geometry is None else next(
            (g for g in geometry if g.tag in _PRIMITIVES), None)
        if geometry is None or shape is None:
            continue
        collision = ET.Element("collision")
        origin = visual.find("origin")
        if origin is not None:
            ET.SubElement(collision, "origin", dict(origin.attrib))
        ET.SubElement(ET.SubElement(collision, "geometry"), shape.tag, dict(shape.attrib))
        out.append(collision)
        names.append(shape.tag + " (" + ", ".join(f"{k} {v}" for k, v in shape.attrib.items())
                     + ")")
    if not out:
        return None
    return StandIn(tuple(out), "its visual " + " and ".join(names))


def _inertial(link: ET.Element) -> tuple[float, FloatArray, FloatArray] | None:
    """(mass [kg], centre of mass (3,) [m], inertia about it (3, 3) [kg·m²]) in the link frame,
    or None when the link has no positive mass and moments."""
    element = link.find("inertial")
    if element is None:
        return None
    try:
        mass_element = element.find("mass")
        mass = float(mass_element.get("value", "0")) if mass_element is not None else 0.0
        tensor = element.find("inertia")
        values = [float(tensor.get(k, "0")) if tensor is not None else 0.0
                  for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")]
        origin = element.find("origin")
        com = _vector(origin, "xyz", "0 0 0")
        rotation = rpy_to_matrix(_vector(origin, "rpy", "0 0 0"))
    except ValueError:
        return None
    xx, xy, xz, yy, yz, zz = values
    local = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    inertia = rotation @ local @ rotation.T
    if not (mass > 0.0 and np.all(np.isfinite(inertia)) and np.all(np.isfinite(com))
            and np.linalg.eigvalsh(inertia)[2] > 0.0):
        return None
    return mass, com, inertia


def _vector(element: ET.Element | None, key: str, default: str) -> FloatArray:
    text = default if element is None else element.get(key, default)
    values = [float(v) for v in text.split()]
    if len(values) != 3:
        raise ValueError(f"{key} {text!r} is not three numbers")
    return np.array(values, dtype=np.float64)


def _z_to(direction: FloatArray) -> FloatArray:
    """A rotation (3, 3) whose z column is the unit ``direction``."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _rpy(rotation: FloatArray) -> FloatArray:
    """Roll, pitch, yaw (3,) [rad] of R = R_z(yaw)·R_y(pitch)·R_x(roll) (URDF's convention)."""
    pitch = float(np.arcsin(np.clip(-rotation[2, 0], -1.0, 1.0)))
    if abs(rotation[2, 0]) < 1.0 - 1e-12:
        roll = float(np.arctan2(rotation[2, 1], rotation[2, 2]))
        yaw = float(np.arctan2(rotation[1, 0], rotation[0, 0]))
    else:  # gimbal lock: yaw absorbs the roll
        roll = 0.0
        yaw = float(np.arctan2(-rotation[0, 1], rotation[1, 1]))
    return np.array([roll, pitch, yaw])


def _collision(centre: FloatArray, rotation: FloatArray, shape: str, **size: float | str
               ) -> ET.Element:
    collision = ET.Element("collision")
    ET.SubElement(collision, "origin", xyz=" ".join(repr(float(v)) for v in centre),
                  rpy=" ".join(repr(float(v)) for v in _rpy(rotation)))
    ET.SubElement(ET.SubElement(collision, "geometry"), shape,
                  {k: v if isinstance(v, str) else repr(float(v)) for k, v in size.items()})
    return collision
