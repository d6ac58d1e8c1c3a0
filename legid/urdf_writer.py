"""The robot's URDF with identified inertials and joint friction written in (``--urdf-out``).

Only what was identified changes: the ``<inertial>`` of every identified body (mass, origin,
inertia) and the ``damping`` / ``friction`` attributes of the identified joints' ``<dynamics>``
(viscous ``fv`` and Coulomb ``fc`` coefficients). Everything else — element order, names,
meshes, attributes, comments and processing instructions inside the root element — is kept as
the XML library reads it (``xml.etree`` with comments kept; text outside the root element other
than the XML declaration is not).

Identified parameters are those of *bodies* as pinocchio builds them: a movable joint's child
link plus every link fixed to it (a foot on a shank, a rotor on a thigh), about the joint frame
(= the child link's frame). The written inertials of such a body's links add up to the
identified body exactly: the fixed links keep their inertials and the joint's child link gets
the remainder when the remainder is itself a physically consistent body; otherwise every link
of the body with a mass gets the same fraction of the identified body as it had of the URDF's
mass (a consistent body scaled is consistent), and a warning says so.

An inertial is written with its origin at the centre of mass, ``rpy="0 0 0"`` and the full
tensor about the centre of mass, with numbers in ``repr`` form (they read back to the same
double).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from legid.errors import ModelError
from legid.identification.pseudo_inertia import check_body, inertia_tensor
from legid.outputs import check_target, write_text
from legid.schema import INERTIAL_PARAMETER_SUFFIXES, inertial_parameter_name

if TYPE_CHECKING:
    from legid.analysis import Analysis

FloatArray = NDArray[np.float64]

#: A remainder (child link of the joint) counts as consistent above this relative margin.
_REMAINDER_MARGIN = 1e-9


@dataclass(frozen=True)
class WrittenUrdf:
    """The rewritten URDF text, what changed and what to know."""

    text: str
    links: tuple[str, ...]
    joints: tuple[str, ...]
    warnings: tuple[str, ...]


def _floats(text: str | None, n: int, what: str) -> FloatArray:
    values = (text or " ".join(["0"] * n)).split()
    try:
        out = np.array([float(v) for v in values], dtype=np.float64)
    except ValueError as err:
        raise ModelError(f"{what}: expected {n} numbers, found {text!r}") from err
    if out.shape != (n,):
        raise ModelError(f"{what}: expected {n} numbers, found {text!r}")
    return out


def _rotation(rpy: FloatArray) -> FloatArray:
    """URDF roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def _origin(element: ET.Element | None, what: str) -> tuple[FloatArray, FloatArray]:
    """(rotation (3, 3), translation (3,)) of an ``<origin>`` (identity when absent)."""
    origin = None if element is None else element.find("origin")
    if origin is None:
        return np.eye(3), np.zeros(3)
    return (_rotation(_floats(origin.get("rpy"), 3, f"{what} origin rpy")),
            _floats(origin.get("xyz"), 3, f"{what} origin xyz"))


def parameters(mass: float, com: FloatArray, inertia_c: FloatArray) -> FloatArray:
    """φ (10,) about the frame of a body of ``mass`` [kg] with centre of mass ``com`` (3,) [m]
    and inertia ``inertia_c`` (3, 3) about it [kg·m²] (pinocchio's order)."""
    shift = float(com @ com) * np.eye(3) - np.outer(com, com)
    inertia = inertia_c + mass * shift
    return np.array([mass, *(mass * com), inertia[0, 0], inertia[0, 1], inertia[1, 1],
                     inertia[0, 2], inertia[1, 2], inertia[2, 2]])


def moved(phi: FloatArray, rotation: FloatArray, translation: FloatArray) -> FloatArray:
    """φ of a body given in frame B, expressed in frame A (``a_from_b`` = rotation, translation)."""
    mass = float(phi[0])
    if mass == 0.0:
        inertia = rotation @ inertia_tensor(phi) @ rotation.T
        return np.array([0.0, 0.0, 0.0, 0.0, inertia[0, 0], inertia[0, 1], inertia[1, 1],
                         inertia[0, 2], inertia[1, 2], inertia[2, 2]])
    com = phi[1:4] / mass
    shift = float(com @ com) * np.eye(3) - np.outer(com, com)
    inertia_c = inertia_tensor(phi) - mass * shift
    return parameters(mass, rotation @ com + translation, rotation @ inertia_c @ rotation.T)


def _link_parameters(link: ET.Element) -> FloatArray:
    """φ of a URDF link's ``<inertial>`` about the link frame (zeros without one)."""
    name = link.get("name", "")
    inertial = link.find("inertial")
    if inertial is None:
        return np.zeros(10)
    rotation, com = _origin(inertial, f"link {name} inertial")
    mass_el, tensor_el = inertial.find("mass"), inertial.find("inertia")
    mass = float(_floats(mass_el.get("value") if mass_el is not None else "0", 1,
                         f"link {name} mass")[0])
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    v = dict(zip(keys, (float(tensor_el.get(k, "0")) if tensor_el is not None else 0.0
                        for k in keys), strict=True))
    tensor = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                       [v["ixz"], v["iyz"], v["izz"]]])
    return parameters(mass, com, rotation @ tensor @ rotation.T)


def _set_inertial(link: ET.Element, phi: FloatArray) -> None:
    """Write φ (about the link frame) into the link's ``<inertial>`` (created when absent)."""
    mass = float(phi[0])
    com = phi[1:4] / mass if mass > 0 else np.zeros(3)
    shift = float(com @ com) * np.eye(3) - np.outer(com, com)
    inertia_c = inertia_tensor(phi) - mass * shift
    inertial = link.find("inertial")
    if inertial is None:
        inertial = ET.Element("inertial")
        inertial.text, inertial.tail = "\n", "\n"
        link.insert(0, inertial)
    for tag in ("origin", "mass", "inertia"):
        if inertial.find(tag) is None:
            child = ET.SubElement(inertial, tag)
            child.tail = "\n"
    origin, mass_el, tensor_el = (inertial.find(t) for t in ("origin", "mass", "inertia"))
    assert origin is not None and mass_el is not None and tensor_el is not None
    origin.set("xyz", " ".join(repr(float(v)) for v in com))
    origin.set("rpy", "0 0 0")
    mass_el.set("value", repr(mass))
    for key, (a, b) in (("ixx", (0, 0)), ("ixy", (0, 1)), ("ixz", (0, 2)), ("iyy", (1, 1)),
                        ("iyz", (1, 2)), ("izz", (2, 2))):
        tensor_el.set(key, repr(float(inertia_c[a, b])))


def _fixed_subtree(body: str, joints: list[ET.Element]) -> list[tuple[str, FloatArray,
                                                                      FloatArray]]:
    """Links fixed to ``body`` (recursively) with ``body_from_link`` (rotation, translation)."""
    out: list[tuple[str, FloatArray, FloatArray]] = []
    stack = [(body, np.eye(3), np.zeros(3))]
    while stack:
        parent, R, p = stack.pop()
        for joint in joints:
            parent_el, child_el = joint.find("parent"), joint.find("child")
            if (joint.get("type") != "fixed" or parent_el is None or child_el is None
                    or parent_el.get("link") != parent):
                continue
            R_j, p_j = _origin(joint, f"joint {joint.get('name')}")
            child = child_el.get("link", "")
            entry = (child, R @ R_j, R @ p_j + p)
            out.append(entry)
            stack.append(entry)
    return out


def identified_urdf(urdf: str, standard: Mapping[str, float],
                    joint_terms: Mapping[str, tuple[float, float]]) -> WrittenUrdf:
    """The URDF text with identified inertials and joint friction written in.

    Args:
        urdf: the robot's URDF text (as in the log, or the ``urdf`` option's file).
        standard: identified inertial parameters by name ``"<link>.<m|mc_x|...>"`` (ten per
            body, about the joint frame; ``ConsistentResult.standard``).
        joint_terms: joint -> (fv [N·m·s/rad], fc [N·m]) to write as damping and friction.
    Raises:
        ModelError: the URDF cannot be parsed, or names a link or joint that it lacks.
    """
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True, insert_pis=True))
    try:
        root = ET.fromstring(urdf, parser=parser)
    except ET.ParseError as err:
        raise ModelError(f"cannot parse the URDF: {err}; pass a valid URDF file") from err
    links = {el.get("name", ""): el for el in root.findall("link")}
    joints = root.findall("joint")
    bodies = sorted({name.rpartition(".")[0] for name in standard})
    warnings: list[str] = []
    changed: list[str] = []
    for body in bodies:
        names = [inertial_parameter_name(body, s) for s in INERTIAL_PARAMETER_SUFFIXES]
        missing = [n for n in names if n not in standard]
        if missing or body not in links:
            raise ModelError(
                f"cannot write body {body!r}: "
                + (f"its parameters lack {', '.join(missing)}" if missing
                   else "the URDF has no such link")
                + "; write the URDF the parameters were identified on"
            )
        phi = np.array([float(standard[n]) for n in names])
        parts = [(child, R, p, _link_parameters(links[child]))
                 for child, R, p in _fixed_subtree(body, joints) if child in links]
        fixed_total = sum((moved(q, R, p) for _, R, p, q in parts), np.zeros(10))
        remainder = phi - fixed_total
        checks = check_body(remainder)
        if not parts or (checks.consistent and checks.relative_min_eigenvalue
                         > _REMAINDER_MARGIN):
            _set_inertial(links[body], remainder)
            changed.append(body)
            continue
        own = _link_parameters(links[body])
        masses = np.array([own[0]] + [q[0] for *_, q in parts])
        if not np.all(masses >= 0) or masses.sum() <= 0:
            masses = np.array([1.0] + [0.0] * len(parts))
        share = masses / masses.sum()
        _set_inertial(links[body], share[0] * phi)
        changed.append(body)
        for (child, R, p, _), fraction in zip(parts, share[1:], strict=True):
            if fraction > 0:  # the body's share, expressed in the child's frame
                _set_inertial(links[child], moved(fraction * phi, R.T, -R.T @ p))
                changed.append(child)
        warnings.append(
            f"body {body}: the identified body minus its fixed links' URDF inertials is not a "
            f"physical body; every link of it with a mass got its URDF mass share of the "
            f"identified body ({', '.join([body] + [c for c, *_ in parts])})"
        )
    by_name = {el.get("name", ""): el for el in joints}
    for joint, (fv, fc) in joint_terms.items():
        element = by_name.get(joint)
        if element is None:
            raise ModelError(f"the URDF has no joint {joint!r}; write the URDF the parameters "
                             "were identified on")
        dynamics = element.find("dynamics")
        if dynamics is None:
            dynamics = ET.SubElement(element, "dynamics")
        dynamics.set("damping", repr(float(fv)))
        dynamics.set("friction", repr(float(fc)))
    text = ET.tostring(root, encoding="unicode")
    if urdf.lstrip().startswith("<?xml"):
        text = urdf.lstrip().split("?>", 1)[0] + "?>\n" + text
    return WrittenUrdf(text + "\n", tuple(changed), tuple(joint_terms), tuple(warnings))


def urdf_values(names: tuple[str, ...], values: FloatArray
                ) -> tuple[dict[str, float], dict[str, tuple[float, float]]]:
    """The (inertial parameters by name, joint -> (fv, fc)) of a standard vector (p,) named
    ``names`` (e.g. ``ConsistentResult.standard_names`` and ``.standard``), for the writer.
    Joints without both ``fv`` and ``fc`` keep their URDF dynamics."""
    by_name = {n: float(v) for n, v in zip(names, values, strict=True)}
    inertial = {n: v for n, v in by_name.items()
                if n.rpartition(".")[2] in INERTIAL_PARAMETER_SUFFIXES}
    joints = {n.rpartition(".")[0] for n in by_name if n.endswith((".fv", ".fc"))}
    terms = {j: (by_name[f"{j}.fv"], by_name[f"{j}.fc"]) for j in sorted(joints)
             if f"{j}.fv" in by_name and f"{j}.fc" in by_name}
    return inertial, terms


def write_urdf(
    path: str | os.PathLike[str],
    urdf: str,
    standard: Mapping[str, float],
    joint_terms: Mapping[str, tuple[float, float]],
    *,
    force: bool = False,
) -> WrittenUrdf:
    """Write :func:`identified_urdf` to ``path`` atomically (never over an existing file
    without ``force``).

    Raises:
        OutputError: the target exists (without ``force``) or cannot be written.
        ModelError: see :func:`identified_urdf`.
    """
    check_target(path, force=force)  # before any work
    written = identified_urdf(urdf, standard, joint_terms)
    write_text(written.text, Path(path), force=force)
    return written


def write_analysis_urdf(analysis: Analysis, path: str | os.PathLike[str], *,
                        force: bool = False) -> WrittenUrdf:
    """Write the analyzed robot's URDF (``urdf`` or the log's) with the ``consistent``
    estimates of every analyzed limb written in (see :func:`write_urdf`).

    Raises:
        OutputError: the target exists (without ``force``) or cannot be written.
        ModelError: no limb has a ``consistent`` estimate.
    """
    inertial: dict[str, float] = {}
    terms: dict[str, tuple[float, float]] = {}
    for limb in analysis.limbs.values():
        outcome = limb.methods.get("consistent")
        standard = None if outcome is None else outcome.result.standard
        if standard is None:
            continue
        more_inertial, more_terms = urdf_values(standard.names, standard.values)
        inertial.update(more_inertial)
        terms.update(more_terms)
    if not inertial:
        raise ModelError("no analyzed limb has a consistent estimate to write: add consistent "
                         "to `methods`")
    return write_urdf(path, analysis.model.urdf, inertial, terms, force=force)
