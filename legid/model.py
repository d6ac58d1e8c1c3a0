"""URDF to pinocchio model, limb discovery and standard parameter names.

The base is the body that carries the IMU (the URDF root when there is none); fixed joints are
lumped into their parent body as pinocchio does. A limb is a chain of movable joints from the
base to a leaf body. Standard parameters are, per movable joint, the 10 inertial parameters of
its (lumped) body about the joint frame in pinocchio's order, named after the joint's URDF child
link (``"<link>.m"``, ``"<link>.I_xx"``, ...), and the joint's own terms (``"<joint>.fv"``...).
This module and :mod:`legid.regressors` are the only ones that import pinocchio.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from legid.errors import ModelError
from legid.schema import (
    INERTIAL_PARAMETER_SUFFIXES,
    inertial_parameter_name,
    joint_parameter_name,
)

FloatArray = NDArray[np.float64]

# Pinocchio joint types legid supports: one degree of freedom, revolute or prismatic.
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_CONTINUOUS = (
    "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned",
)
_PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")
_FOOT_HINTS = ("foot", "toe", "tip", "wheel")


@dataclass(frozen=True)
class Limb:
    """A serial chain of movable joints from the base to a leaf body.

    Attributes:
        name: limb name, e.g. ``"LF"``.
        joints: joint names, base to tip (joint k moves link k, 1-based in the paper).
        links: the URDF child link of each joint (names the link's parameters).
        foot: the leaf link of the chain (may be a fixed child of the last joint's link).
    """

    name: str
    joints: tuple[str, ...]
    links: tuple[str, ...]
    foot: str


@dataclass(frozen=True)
class FootSphere:
    """A spherical foot: ``center`` (3,) in the foot link frame [m] and ``radius`` [m] (0: a
    point foot). Its ground contact point is ``center − radius·up``."""

    center: FloatArray
    radius: float


@dataclass(frozen=True)
class _UrdfJoint:
    name: str
    kind: str
    parent: str
    child: str


class RobotModel:
    """A robot description as pinocchio models plus the limb table.

    Attributes:
        urdf: the URDF text the model was built from (after removing a root ``floating`` joint).
        base_link: the URDF root link; its frame is the base frame of every regressor.
        imu_link: the URDF link of the IMU, or None (the base frame is then used).
        limbs: the limbs, in the order of the model's joints.
        joint_names: every movable joint, in pinocchio's order.
        pinocchio_model: the fixed-base pinocchio model (the base is the universe body).
        imu_rotation_in_base: (3, 3) base_from_imu rotation.
        imu_position_in_base: (3,) IMU origin in the base frame [m].
    """

    def __init__(
        self,
        urdf: str,
        pinocchio_model: pin.Model,
        *,
        base_link: str,
        imu_link: str | None,
        limbs: tuple[Limb, ...],
        urdf_joints: Mapping[str, _UrdfJoint],
        imu_rotation_in_base: FloatArray,
        imu_position_in_base: FloatArray,
    ) -> None:
        self.urdf = urdf
        self.pinocchio_model = pinocchio_model
        self.base_link = base_link
        self.imu_link = imu_link
        self.limbs = limbs
        self.joint_names: tuple[str, ...] = tuple(pinocchio_model.names[1:])
        self.imu_rotation_in_base = imu_rotation_in_base
        self.imu_position_in_base = imu_position_in_base
        self._urdf_joints = dict(urdf_joints)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf_file(
        cls,
        path: str | os.PathLike[str],
        *,
        base_link: str | None = None,
        imu_link: str | None = None,
        limbs: Mapping[str, Sequence[str]] | None = None,
    ) -> RobotModel:
        """Read a URDF file and build the model (see :meth:`from_urdf`)."""
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as err:
            raise ModelError(f"cannot read URDF {path}: {err}; pass an existing file") from err
        return cls.from_urdf(text, base_link=base_link, imu_link=imu_link, limbs=limbs)

    @classmethod
    def from_urdf(
        cls,
        urdf: str,
        *,
        base_link: str | None = None,
        imu_link: str | None = None,
        limbs: Mapping[str, Sequence[str]] | None = None,
    ) -> RobotModel:
        """Build the model from URDF text.

        Args:
            urdf: URDF XML text (meshes are not needed).
            base_link: the expected base link, checked: it must be on the root body (the root
                link or a link fixed to it). The base frame is always the root link's frame.
            imu_link: the IMU link; default: the only link whose name contains ``imu``, if any.
            limbs: limb name -> joint names base to tip, overriding discovery.
        """
        root_xml, joints = _parse_urdf(urdf)
        text = ET.tostring(root_xml, encoding="unicode")
        try:
            model = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError) as err:
            raise ModelError(f"pinocchio cannot build a model from the URDF: {err}") from err
        for j in range(1, model.njoints):
            shortname = model.joints[j].shortname()
            if shortname not in _REVOLUTE + _CONTINUOUS + _PRISMATIC:
                raise ModelError(
                    f"joint {model.names[j]!r} is a {shortname}; expected revolute, continuous "
                    "or prismatic joints only; lock it or make it fixed in the URDF"
                )
        links = [el.get("name", "") for el in root_xml.findall("link")]
        root_link = _root_link(links, joints)
        carrier = _carrying_joints(links, joints)
        if base_link is not None:
            if base_link not in carrier:
                raise ModelError(f"base link {base_link!r} is not in the URDF; links: {links}")
            if carrier[base_link] is not None:
                raise ModelError(
                    f"base link {base_link!r} is moved by joint {carrier[base_link]!r}; expected "
                    f"the root body ({root_link!r} or a link fixed to it)"
                )
        if imu_link is None:
            candidates = [name for name in links if "imu" in name.lower()]
            imu_link = candidates[0] if len(candidates) == 1 else None
        elif imu_link not in carrier:
            raise ModelError(f"IMU link {imu_link!r} is not in the URDF; links: {links}")
        if imu_link is not None and carrier[imu_link] is not None:
            raise ModelError(
                f"IMU link {imu_link!r} is moved by joint {carrier[imu_link]!r}; legid needs the "
                "IMU on the root body; re-root the URDF at the IMU body"
            )
        rotation, position = _imu_in_base(model, imu_link)
        limb_table = _discover_limbs(model) if limbs is None else _validate_limbs(model, limbs)
        limb_objects = tuple(
            Limb(
                name=name,
                joints=tuple(chain),
                links=tuple(joints[j].child for j in chain),
                foot=_foot(joints[chain[-1]].child, joints),
            )
            for name, chain in limb_table.items()
        )
        return cls(
            text,
            model,
            base_link=root_link,
            imu_link=imu_link,
            limbs=limb_objects,
            urdf_joints=joints,
            imu_rotation_in_base=rotation,
            imu_position_in_base=position,
        )

    # ------------------------------------------------------------------ queries
    def limb(self, name: str) -> Limb:
        """The limb called ``name``."""
        for limb in self.limbs:
            if limb.name == name:
                return limb
        raise ModelError(
            f"no limb {name!r}; the model has {[limb.name for limb in self.limbs]}"
        )

    def link_of_joint(self, joint: str) -> str:
        """The URDF child link of a movable joint."""
        if joint not in self._urdf_joints:
            raise ModelError(f"no joint {joint!r} in the URDF; joints: {self.joint_names}")
        return self._urdf_joints[joint].child

    def foot_sphere(self, limb: str) -> FootSphere:
        """The collision sphere of a limb's foot link (a point foot at its origin if none).

        When the foot has several sphere collisions, the lowest one at the zero pose (largest
        downward extent along the foot frame's −z) is taken.
        """
        foot = self.limb(limb).foot
        root = ET.fromstring(self.urdf)
        best: FootSphere | None = None
        for link in root.findall("link"):
            if link.get("name") != foot:
                continue
            for collision in link.findall("collision"):
                sphere = collision.find("geometry/sphere")
                if sphere is None:
                    continue
                origin = collision.find("origin")
                xyz = (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()
                center = np.array([float(v) for v in xyz], dtype=np.float64)
                candidate = FootSphere(center, float(sphere.get("radius", "0")))
                if best is None or candidate.center[2] - candidate.radius < (
                    best.center[2] - best.radius
                ):
                    best = candidate
        return best if best is not None else FootSphere(np.zeros(3), 0.0)

    def free_flyer_model(self) -> pin.Model:
        """The pinocchio model with a free-flyer root joint (nq = 7 + ..., nv = 6 + ...)."""
        try:
            return pin.buildModelFromXML(self.urdf, pin.JointModelFreeFlyer())
        except (RuntimeError, ValueError) as err:  # pragma: no cover - built once already
            raise ModelError(f"pinocchio cannot build a free-flyer model: {err}") from err

    def standard_parameters(self) -> dict[str, float]:
        """The URDF's standard parameters of every movable joint's body and the joint terms.

        Inertial parameters are about the joint frame, pinocchio's order, of the lumped body
        (the joint's child link plus links fixed to it) [kg, kg·m, kg·m²]; per joint ``fv`` =
        URDF ``damping`` [N·m·s/rad], ``fc`` = URDF ``friction`` [N·m], ``fo`` = 0 [N·m] and
        ``ia`` = pinocchio's armature [kg·m²].
        """
        model = self.pinocchio_model
        values: dict[str, float] = {}
        for j in range(1, model.njoints):
            joint = model.names[j]
            link = self._urdf_joints[joint].child
            dynamic = model.inertias[j].toDynamicParameters()
            for suffix, value in zip(INERTIAL_PARAMETER_SUFFIXES, dynamic, strict=True):
                values[inertial_parameter_name(link, suffix)] = float(value)
            iv = model.joints[j].idx_v
            values[joint_parameter_name(joint, "fv")] = float(model.damping[iv])
            values[joint_parameter_name(joint, "fc")] = float(model.friction[iv])
            values[joint_parameter_name(joint, "fo")] = 0.0
            values[joint_parameter_name(joint, "ia")] = float(model.armature[iv])
        return values


# ---------------------------------------------------------------------- URDF helpers
def _parse_urdf(urdf: str) -> tuple[ET.Element, dict[str, _UrdfJoint]]:
    """Parse URDF text; drop a root ``floating``/``planar`` joint and its empty parent link."""
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError as err:
        raise ModelError(f"the robot description is not valid XML: {err}") from err
    if root.tag != "robot":
        raise ModelError(f"expected a URDF <robot> element, found <{root.tag}>")
    joints: dict[str, _UrdfJoint] = {}
    for el in root.findall("joint"):
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None:
            raise ModelError(f"URDF joint {el.get('name')!r} lacks <parent> or <child>")
        name = el.get("name", "")
        joints[name] = _UrdfJoint(name, el.get("type", ""), parent.get("link", ""),
                                  child.get("link", ""))
    links = [el.get("name", "") for el in root.findall("link")]
    if not links:
        raise ModelError("the URDF has no <link>; expected a robot description")
    top = _root_link(links, joints)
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
            del joints[joint.name]
            break
    return root, joints


def _root_link(links: Sequence[str], joints: Mapping[str, _UrdfJoint]) -> str:
    children = {j.child for j in joints.values()}
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise ModelError(f"expected one URDF root link, found {roots}; fix the joint tree")
    return roots[0]


def _carrying_joints(
    links: Sequence[str], joints: Mapping[str, _UrdfJoint]
) -> dict[str, str | None]:
    """Link -> the movable joint that moves its (lumped) body, None for the root body."""
    parent_joint = {j.child: j for j in joints.values()}
    carrier: dict[str, str | None] = {}
    for link in links:
        current: str | None = link
        found: str | None = None
        while current in parent_joint:
            joint = parent_joint[current]
            if joint.kind != "fixed":
                found = joint.name
                break
            current = joint.parent
        carrier[link] = found
    return carrier


def _imu_in_base(model: pin.Model, imu_link: str | None) -> tuple[FloatArray, FloatArray]:
    """(base_from_imu rotation (3, 3), IMU position in the base frame (3,) [m]).

    The base frame is the URDF root link's frame (pinocchio's universe in the fixed-base model).
    """
    if imu_link is None:
        return np.eye(3), np.zeros(3)
    if not model.existFrame(imu_link, pin.FrameType.BODY):
        raise ModelError(f"pinocchio has no body frame {imu_link!r}; check the URDF link names")
    frame = model.frames[model.getFrameId(imu_link, pin.FrameType.BODY)]
    if frame.parentJoint != 0:  # pragma: no cover - excluded by the carrier check
        raise ModelError(f"IMU link {imu_link!r} is not on the base body")
    base_from_imu = frame.placement
    return np.array(base_from_imu.rotation, dtype=np.float64), np.array(
        base_from_imu.translation, dtype=np.float64
    )


def _chain_to(model: pin.Model, joint: int) -> list[int]:
    chain = []
    while joint != 0:
        chain.append(joint)
        joint = model.parents[joint]
    return chain[::-1]


def _discover_limbs(model: pin.Model) -> dict[str, list[str]]:
    has_child = {model.parents[j] for j in range(1, model.njoints)}
    leaves = [j for j in range(1, model.njoints) if j not in has_child]
    table: dict[str, list[str]] = {}
    for leaf in leaves:
        chain = [model.names[j] for j in _chain_to(model, leaf)]
        name = _limb_name(chain)
        unique, k = name, 2
        while unique in table:
            unique, k = f"{name}_{k}", k + 1
        table[unique] = chain
    if not table:
        raise ModelError("the URDF has no movable joint; expected at least one limb")
    return table


def _limb_name(chain: Sequence[str]) -> str:
    """Common prefix of the joint names, trimmed of separators; else the first joint's name."""
    prefix = os.path.commonprefix(list(chain)) if len(chain) > 1 else ""  # noqa: RUF071
    # Cut at the last separator so that "FL_hip", "FL_thigh" give "FL", not "FL_".
    cut = max(prefix.rfind(sep) for sep in "_-./:")
    name = prefix[:cut] if cut > 0 else ""
    return name.strip("_-./:") or chain[0]


def _validate_limbs(
    model: pin.Model, limbs: Mapping[str, Sequence[str]]
) -> dict[str, list[str]]:
    table: dict[str, list[str]] = {}
    names = list(model.names)
    for limb, chain in limbs.items():
        if not chain:
            raise ModelError(f"limb {limb!r} has no joints; expected joint names base to tip")
        previous = 0
        for joint in chain:
            if joint not in names[1:]:
                raise ModelError(
                    f"limb {limb!r}: no movable joint {joint!r}; movable joints: {names[1:]}"
                )
            j = names.index(joint)
            if model.parents[j] != previous:
                raise ModelError(
                    f"limb {limb!r}: joint {joint!r} does not follow "
                    f"{names[previous] if previous else 'the base'}; expected a chain from the "
                    "base to the tip"
                )
            previous = j
        table[str(limb)] = list(chain)
    return table


def _foot(link: str, joints: Mapping[str, _UrdfJoint]) -> str:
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
