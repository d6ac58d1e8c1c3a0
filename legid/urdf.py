"""URDF text -> a checked joint tree, before anything is handed to pinocchio.

A robot description comes from a log, i.e. from untrusted input. pinocchio (through urdfdom)
hangs or crashes on some descriptions that are not trees, and silently accepts values no rigid
body has. Everything it would choke on is refused here with a :class:`ModelError` naming the
link or joint: duplicate names, joints naming missing links, a link with two parents, cycles,
parts not connected to the root, a tree deeper than :data:`MAX_TREE_DEPTH`, a zero or non-finite
joint axis, non-finite inertial values, a negative mass or a negative principal moment of
inertia. Inertias that are merely physically inconsistent (a principal moment larger than the
sum of the other two, a massless link with inertia) are reported as warnings: legid identifies
the parameters from data and never uses the URDF's inertial values for it, and real
descriptions carry such CAD-export errors (pybullet_data's mini cheetah thighs, xArm 6 link 3).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from legid.errors import ModelError

__all__ = [
    "MAX_TREE_DEPTH",
    "UrdfJoint",
    "UrdfTree",
    "carrying_joints",
    "foot_of",
    "parse_urdf",
]

MAX_TREE_DEPTH = 1000
"""Longest chain of links accepted. pinocchio 4.1 overflows its stack (a segfault, no message)
somewhere between 3,000 and 5,000 links; real robots have chains of at most a few dozen."""
MOVABLE = ("revolute", "continuous", "prismatic")
_FOOT_HINTS = ("foot", "toe", "tip", "wheel")
_MIN_AXIS_NORM = 1e-9  # pinocchio normalizes the axis; below this there is no direction
_INERTIA_TOLERANCE = 1e-6  # relative to the trace: printed URDF values are rounded


@dataclass(frozen=True)
class UrdfJoint:
    """One URDF joint: its name, type (``revolute``, ``fixed``...), parent and child links."""

    name: str
    kind: str
    parent: str
    child: str


@dataclass(frozen=True)
class UrdfTree:
    """A URDF checked to be a tree (a root ``floating``/``planar`` joint removed).

    Attributes:
        root: the parsed ``<robot>`` element (as pinocchio will read it).
        links: link names, in file order.
        joints: joint name -> joint.
        root_link: the link without a parent joint.
        warnings: physically inconsistent inertias of moving bodies (see the module docstring).
    """

    root: ET.Element
    links: tuple[str, ...]
    joints: Mapping[str, UrdfJoint]
    root_link: str
    warnings: tuple[str, ...]


def parse_urdf(urdf: str) -> UrdfTree:
    """Parse and check URDF text (see the module docstring for what is refused).

    Raises:
        ModelError: not XML, not a ``<robot>``, not a tree, or values no rigid body has.
    """
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError as err:
        raise ModelError(f"the robot description is not valid XML: {err}") from err
    if root.tag != "robot":
        raise ModelError(f"expected a URDF <robot> element, found <{root.tag}>")
    links = [el.get("name", "") for el in root.findall("link")]
    if not links:
        raise ModelError("the URDF has no <link>; expected a robot description")
    joints = _joints(root)
    top = _check_tree(links, joints)
    for el in root.findall("joint"):
        _check_axis(el)
    joints, links, top = _drop_floating_root(root, joints, links, top)
    carrier = carrying_joints(links, joints)
    warnings = []
    for el in root.findall("link"):
        name = el.get("name", "")
        problem = _inertial_problem(el)
        if problem and carrier.get(name) is not None:
            warnings.append(
                f"URDF link {name!r}: {problem}; no rigid body has this inertia (legid "
                "identifies the parameters from data, but comparisons with the URDF's values "
                "are meaningless for this link)"
            )
    return UrdfTree(root, tuple(links), joints, top, tuple(warnings))


def _joints(root: ET.Element) -> dict[str, UrdfJoint]:
    joints: dict[str, UrdfJoint] = {}
    for el in root.findall("joint"):
        parent, child = el.find("parent"), el.find("child")
        name = el.get("name", "")
        if parent is None or child is None:
            raise ModelError(f"URDF joint {name!r} lacks <parent> or <child>")
        if name in joints:
            raise ModelError(f"URDF joint name {name!r} appears twice; joint names must differ")
        joints[name] = UrdfJoint(
            name, el.get("type", ""), parent.get("link", ""), child.get("link", "")
        )
    return joints


def _check_tree(links: Sequence[str], joints: Mapping[str, UrdfJoint]) -> str:
    """The root link of a tree of ``links`` and ``joints``; ModelError when it is not a tree."""
    seen: set[str] = set()
    for name in links:
        if name in seen:
            raise ModelError(f"URDF link name {name!r} appears twice; link names must differ")
        seen.add(name)
    parent_of: dict[str, str] = {}
    children: dict[str, list[str]] = {}
    for joint in joints.values():
        for role, link in (("parent", joint.parent), ("child", joint.child)):
            if link not in seen:
                raise ModelError(
                    f"URDF joint {joint.name!r}: its {role} link {link!r} is not a <link> of the "
                    "description; fix the joint or add the link"
                )
        if joint.child in parent_of:
            raise ModelError(
                f"URDF link {joint.child!r} is the child of two joints ({parent_of[joint.child]!r}"
                f" and {joint.name!r}); a link has one parent joint in a tree"
            )
        parent_of[joint.child] = joint.name
        children.setdefault(joint.parent, []).append(joint.child)
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        hint = "every link has a parent joint: the joints form a cycle" if not roots else (
            "the description has several disconnected parts")
        raise ModelError(f"expected one URDF root link, found {roots} ({hint}); fix the joint tree")
    depth = {roots[0]: 0}
    frontier = [roots[0]]
    while frontier:
        link = frontier.pop()
        for child in children.get(link, []):
            depth[child] = depth[link] + 1
            if depth[child] > MAX_TREE_DEPTH:
                raise ModelError(
                    f"the URDF's joint tree is more than {MAX_TREE_DEPTH} links deep (at link "
                    f"{child!r}); legid accepts chains of at most {MAX_TREE_DEPTH} links"
                )
            frontier.append(child)
    unreachable = [name for name in links if name not in depth]
    if unreachable:
        raise ModelError(
            f"URDF links {unreachable[:6]} are not connected to the root link {roots[0]!r} (their "
            "joints form a cycle); fix the joint tree"
        )
    return roots[0]


def _numbers(text: str, what: str, count: int) -> list[float]:
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ModelError(f"{what} is {text!r}; expected {count} finite numbers")
    return values


def _check_axis(el: ET.Element) -> None:
    if el.get("type") not in MOVABLE:
        return
    axis = el.find("axis")
    if axis is None:
        return  # URDF default: (1, 0, 0)
    name = el.get("name", "")
    xyz = _numbers(axis.get("xyz", "1 0 0"), f"the axis of URDF joint {name!r}", 3)
    if math.sqrt(sum(v * v for v in xyz)) < _MIN_AXIS_NORM:
        raise ModelError(
            f"URDF joint {name!r} has the axis {axis.get('xyz')!r}, which has no direction; "
            "expected a non-zero vector such as '0 0 1'"
        )


def _inertial_problem(link: ET.Element) -> str:
    """'' for a rigid body's inertial; a description of a physical inconsistency otherwise.

    Raises:
        ModelError: non-finite values, a negative mass or a negative principal moment.
    """
    inertial = link.find("inertial")
    if inertial is None:
        return ""
    name = link.get("name", "")
    mass_el, inertia_el = inertial.find("mass"), inertial.find("inertia")
    mass = 0.0
    if mass_el is not None:
        mass = _numbers(mass_el.get("value", "0"), f"the mass of URDF link {name!r}", 1)[0]
    if mass < 0:
        raise ModelError(
            f"URDF link {name!r} has a negative mass ({mass:g} kg); expected a mass >= 0"
        )
    if inertia_el is None:
        return ""
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    xx, xy, xz, yy, yz, zz = (
        _numbers(inertia_el.get(k, "0"), f"{k} of URDF link {name!r}", 1)[0] for k in keys
    )
    moments = np.linalg.eigvalsh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
    trace = float(np.sum(np.abs(moments)))
    tolerance = _INERTIA_TOLERANCE * trace
    if moments[0] < -tolerance:
        raise ModelError(
            f"URDF link {name!r} has an inertia with a negative principal moment "
            f"({moments[0]:.3g} kg·m²; principal moments {np.round(moments, 12).tolist()}): not "
            "a rigid body; fix its <inertia>"
        )
    if moments[2] > moments[0] + moments[1] + tolerance:
        excess = (moments[2] - moments[0] - moments[1]) / max(moments[2], 1e-300)
        return (
            f"its principal moments of inertia {np.round(moments, 12).tolist()} kg·m² violate "
            f"the triangle inequality (the largest exceeds the sum of the others by "
            f"{100 * excess:.2g}%)"
        )
    if mass == 0 and trace > 0:
        return "it has no mass but a non-zero inertia"
    return ""


def _drop_floating_root(
    root: ET.Element, joints: dict[str, UrdfJoint], links: list[str], top: str
) -> tuple[dict[str, UrdfJoint], list[str], str]:
    """Remove a root ``floating``/``planar`` joint and its (empty) parent link."""
    for el in root.findall("joint"):
        joint = joints[el.get("name", "")]
        if joint.parent == top and joint.kind in ("floating", "planar"):
            siblings = [j for j in joints.values() if j.parent == top]
            if len(siblings) != 1:
                raise ModelError(
                    f"root link {top!r} has a {joint.kind} joint and other children; expected "
                    "the floating joint to be the root's only child"
                )
            root.remove(el)
            for link_el in root.findall("link"):
                if link_el.get("name") == top:
                    root.remove(link_el)
            joints = {k: v for k, v in joints.items() if k != joint.name}
            return joints, [name for name in links if name != top], joint.child
    return joints, links, top


def carrying_joints(
    links: Sequence[str], joints: Mapping[str, UrdfJoint]
) -> dict[str, str | None]:
    """Link -> the movable joint that moves its (lumped) body, None for the root body.

    ``links`` and ``joints`` must form a tree (as :func:`parse_urdf` checks).
    """
    parent_joint = {j.child: j for j in joints.values()}
    carrier: dict[str, str | None] = {}
    for link in links:
        current: str | None = link
        found: str | None = None
        for _ in range(len(links)):  # a tree has no longer path; guards against a cycle
            if current not in parent_joint:
                break
            joint = parent_joint[current]
            if joint.kind != "fixed":
                found = joint.name
                break
            current = joint.parent
        carrier[link] = found
    return carrier


def foot_of(link: str, joints: Mapping[str, UrdfJoint]) -> str:
    """The leaf of the fixed subtree below ``link`` (preferring names like foot/toe)."""
    fixed_children: dict[str, list[str]] = {}
    for j in joints.values():
        if j.kind == "fixed":
            fixed_children.setdefault(j.parent, []).append(j.child)
    leaves: list[str] = []
    stack = [link]
    while stack:
        current = stack.pop()
        kids = fixed_children.get(current, [])
        if not kids:
            leaves.append(current)
        stack.extend(kids)
    hinted = [leaf for leaf in leaves if any(h in leaf.lower() for h in _FOOT_HINTS)]
    if len(hinted) == 1:
        return hinted[0]
    return leaves[0] if len(leaves) == 1 else link
