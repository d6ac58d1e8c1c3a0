"""URDF to pinocchio model, limb discovery and standard parameter names.

The base is the body that carries the IMU (the URDF root when there is none); fixed joints are
lumped into their parent body as pinocchio does. A limb is a chain of movable joints from the
base to a leaf body. Standard parameters are, per movable joint, the 10 inertial parameters of
its (lumped) body about the joint frame in pinocchio's order, named after the joint's URDF child
link (``"<link>.m"``, ``"<link>.I_xx"``, ...), and the joint's own terms (``"<joint>.fv"``...).
This module and :mod:`legid.regressors` are the only ones that import pinocchio.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import xml.etree.ElementTree as ET
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from legid.errors import ModelError
from legid.schema import (
    INERTIAL_PARAMETER_SUFFIXES,
    inertial_parameter_name,
    joint_parameter_name,
)
from legid.text_input import read_text_file
from legid.urdf import UrdfJoint, carrying_joints, foot_of, parse_urdf

FloatArray = NDArray[np.float64]

# Pinocchio joint types legid supports: one degree of freedom, revolute or prismatic.
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_CONTINUOUS = (
    "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned",
)
_PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")
_BODY = pin.FrameType.BODY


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
        warnings: what is odd in the description but does not stop the analysis (inertias of
            moving links that no rigid body has; ``legid.urdf``).
    """

    def __init__(
        self,
        urdf: str,
        pinocchio_model: pin.Model,
        *,
        base_link: str,
        imu_link: str | None,
        limbs: tuple[Limb, ...],
        urdf_joints: Mapping[str, UrdfJoint],
        imu_rotation_in_base: FloatArray,
        imu_position_in_base: FloatArray,
        warnings: tuple[str, ...] = (),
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
        self.warnings = warnings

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
        """Read a URDF file and build the model (see :meth:`from_urdf`).

        Raises:
            OptionError: (option ``urdf``) the path is not a readable UTF-8 text file.
            ModelError: the description cannot be a robot model.
        """
        text = read_text_file(path, option="urdf", what="a URDF robot description")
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

        Raises:
            ModelError: not a tree, values no rigid body has (``legid.urdf``), joints legid
                does not support, or a limb table that is not a chain from the base.
        """
        tree = parse_urdf(urdf)
        joints = tree.joints
        text = ET.tostring(tree.root, encoding="unicode")
        model = _build(text)
        for j in range(1, model.njoints):
            shortname = model.joints[j].shortname()
            if shortname not in _REVOLUTE + _CONTINUOUS + _PRISMATIC:
                raise ModelError(
                    f"joint {model.names[j]!r} is a {shortname}; expected revolute, continuous "
                    "or prismatic joints only; lock it or make it fixed in the URDF"
                )
        links = list(tree.links)
        root_link = tree.root_link
        carrier = carrying_joints(links, joints)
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
                foot=foot_of(joints[chain[-1]].child, joints),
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
            warnings=tree.warnings,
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
        try:  # the description was built once already: no stderr to capture
            return pin.buildModelFromXML(self.urdf, pin.JointModelFreeFlyer())
        except (RuntimeError, ValueError) as err:  # pragma: no cover - built once already
            raise ModelError(f"pinocchio cannot build a free-flyer model: {err}") from err

    def reduced_free_flyer_model(self, keep: Sequence[str]) -> pin.Model:
        """The free-flyer model with every movable joint but ``keep`` locked at zero.

        Frames keep their URDF names; links and joints may share a name (look frames up by
        name and type). pinocchio's ``buildReducedModel`` itself cannot tell such frames apart,
        so every non-joint frame whose name is not unique is renamed while it runs.
        """
        full = self.free_flyer_model()
        unknown = [name for name in keep if name not in self.joint_names]
        if unknown:
            raise ModelError(f"no movable joints {unknown}; joints: {self.joint_names}")
        lock = [full.getJointId(name) for name in self.joint_names if name not in keep]
        counts = Counter(f.name for f in full.frames)
        original: dict[str, str] = {}
        for i, frame in enumerate(full.frames):
            if frame.type != pin.FrameType.JOINT and counts[frame.name] > 1:
                temporary = f"{frame.name}#legid-frame-{i}"
                original[temporary] = frame.name
                frame.name = temporary
                full.frames[i] = frame
        try:
            reduced = pin.buildReducedModel(full, lock, pin.neutral(full))
        except (RuntimeError, ValueError) as err:  # pragma: no cover - pinocchio internals
            raise ModelError(f"cannot lock the joints other than {list(keep)}: {err}") from err
        for i, frame in enumerate(reduced.frames):
            if frame.name in original:
                frame.name = original[frame.name]
                reduced.frames[i] = frame
        return reduced

    def body_frame(self, model: pin.Model, link: str) -> int:
        """The id of the BODY frame of URDF link ``link`` in ``model`` (this robot's model or a
        reduced one): by name and type, since a joint may share the link's name."""
        if not model.existFrame(link, _BODY):
            raise ModelError(
                f"pinocchio has no body frame for link {link!r}; check the URDF link names"
            )
        return int(model.getFrameId(link, _BODY))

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
            link = self.link_of_joint(joint)
            dynamic = model.inertias[j].toDynamicParameters()
            for suffix, value in zip(INERTIAL_PARAMETER_SUFFIXES, dynamic, strict=True):
                values[inertial_parameter_name(link, suffix)] = float(value)
            iv = model.joints[j].idx_v
            values[joint_parameter_name(joint, "fv")] = float(model.damping[iv])
            values[joint_parameter_name(joint, "fc")] = float(model.friction[iv])
            values[joint_parameter_name(joint, "fo")] = 0.0
            values[joint_parameter_name(joint, "ia")] = float(model.armature[iv])
        return values


# ---------------------------------------------------------------------- pinocchio helpers
@contextlib.contextmanager
def _stderr_captured() -> Iterator[list[str]]:
    """Capture what C++ code writes to file descriptor 2 (urdfdom's ``Error:`` lines), so that
    it becomes part of a one-line ModelError instead of noise on the terminal."""
    lines: list[str] = []
    try:
        saved = os.dup(2)
    except OSError:  # pragma: no cover - no stderr descriptor
        yield lines
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text = sink.read().decode("utf-8", errors="replace")
            lines.extend(line.strip() for line in text.splitlines() if line.strip())


def _build(urdf: str) -> pin.Model:
    """pinocchio's fixed-base model of checked URDF text; its complaints in a one-line
    ModelError."""
    with _stderr_captured() as complaints:
        try:
            model = pin.buildModelFromXML(urdf)
            error: Exception | None = None
        except (RuntimeError, ValueError) as err:
            error = err
    if error is not None:
        detail = "; ".join(line.removeprefix("Error:").strip() for line in complaints
                           if not line.startswith("at line"))
        raise ModelError(
            f"pinocchio cannot build a model from the URDF: {detail or error}"
        ) from error
    return model


def _imu_in_base(model: pin.Model, imu_link: str | None) -> tuple[FloatArray, FloatArray]:
    """(base_from_imu rotation (3, 3), IMU position in the base frame (3,) [m]).

    The base frame is the URDF root link's frame (pinocchio's universe in the fixed-base model).
    """
    if imu_link is None:
        return np.eye(3), np.zeros(3)
    if not model.existFrame(imu_link, _BODY):
        raise ModelError(f"pinocchio has no body frame {imu_link!r}; check the URDF link names")
    frame = model.frames[model.getFrameId(imu_link, _BODY)]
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
