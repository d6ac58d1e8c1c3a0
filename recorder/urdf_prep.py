"""Prepare a URDF for PyBullet without changing its dynamics as pinocchio reads them.

Mesh references are resolved with :func:`legid.mesh_paths.resolve_mesh` (``package://``, relative
and ``file://`` paths the way ROS tools do, inside the URDF's folder and package and the search
paths only) and made absolute; a ``<visual>`` or ``<collision>`` whose mesh is not found is
removed, and a warning names it and what replaces it: a link left without collision shapes
gets a primitive that stands in for it, sized from its inertia (``recorder.mesh_standin``).
A link without ``<inertial>`` gets an explicit zero one (the root 1e-9 kg, which PyBullet
needs to let the body move): the URDF (and pinocchio) mean massless, PyBullet would otherwise
give it 1 kg and a unit inertia (Go1's root ``base``: a 14.1 kg robot for pinocchio's 13.1).

An inertia whose principal moments violate the triangle inequality (no rigid body has it; the
largest above the sum of the others) is set to *zero* by PyBullet's importer ("Bad inertia
tensor properties"), so the simulated link would have no rotational inertia while the truth
the log records (pinocchio, from the same text) has the URDF's: pybullet_data's mini_cheetah
thighs (4.2 % over) lost 0.4–2.1 g·m² each, a leg mode became 270× lighter than its joint's
diagonal inertia and the identified base parameters disagreed with the recorded truth by up
to 18 %. :func:`physical_inertia` moves the principal moments to the nearest physical ones
(Euclidean, with a margin of :data:`TRIANGLE_MARGIN`) in the same principal axes, and a
warning names the links: PyBullet and pinocchio then simulate and record the same body.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from legid.errors import ModelError
from legid.mesh_paths import resolve_mesh
from recorder.mesh_standin import LinkJoints, link_joints, stand_in

__all__ = ["PreparedUrdf", "physical_inertia", "prepare_urdf", "strip_unresolved_meshes"]

TRIANGLE_MARGIN = 1e-6  # [-] share of the largest principal moment kept below the others' sum
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def physical_inertia(inertia: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """The nearest inertia (3, 3) [kg·m²] that satisfies the triangle inequality with margin,
    in the same principal axes, or None when ``inertia`` already does (or has no moments).

    The principal moments λ₁ ≤ λ₂ ≤ λ₃ with d = λ₃ − λ₁ − λ₂ > 0 move to the plane
    λ₃ = λ₁ + λ₂ along its normal (each by d/3: the Euclidean projection), then λ₃ down by
    :data:`TRIANGLE_MARGIN` · λ₃, so PyBullet's strict check passes after its own
    diagonalisation; negative moments are first raised to 0.
    """
    moments, axes = np.linalg.eigh(inertia)
    if moments[2] <= 0.0 or moments[2] <= moments[0] + moments[1]:
        return None
    moments = np.maximum(moments, 0.0)
    d = moments[2] - moments[0] - moments[1]
    if d > 0.0:
        moments = moments + np.array([d, d, -d]) / 3.0
    moments[2] -= TRIANGLE_MARGIN * moments[2]
    return np.asarray(axes @ np.diag(moments) @ axes.T, dtype=np.float64)


def _repair_inertia(link: ET.Element) -> float:
    """Make a link's ``<inertia>`` physical in place; the largest change of a principal
    moment [kg·m²] (0 when it already was)."""
    element = link.find("inertial/inertia")
    if element is None:
        return 0.0
    try:
        xx, xy, xz, yy, yz, zz = (float(element.get(k, "0")) for k in _INERTIA_KEYS)
    except ValueError:
        return 0.0  # not numbers: the model's own checks report it
    tensor = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    if not np.all(np.isfinite(tensor)):
        return 0.0
    fixed = physical_inertia(tensor)
    if fixed is None:
        return 0.0
    for key, (i, j) in zip(_INERTIA_KEYS, ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)),
                           strict=True):
        element.set(key, repr(float(fixed[i, j])))
    return float(np.max(np.abs(np.linalg.eigvalsh(fixed) - np.linalg.eigvalsh(tensor))))


@dataclass(frozen=True)
class PreparedUrdf:
    """A URDF ready for PyBullet.

    Attributes:
        text: the URDF with absolute mesh paths and the unresolved meshes removed.
        warnings: one line per link with collision meshes not found, naming them and what
            replaces them (the link's other collision shapes, a stand-in with its size, or
            nothing), and one per visual mesh not found.
    """

    text: str
    warnings: tuple[str, ...] = field(default=())


def prepare_urdf(
    urdf_text: str, base_dir: Path | None = None, search_paths: Sequence[Path] = ()
) -> PreparedUrdf:
    """Resolve the meshes of ``urdf_text`` (its folder ``base_dir``) and fill missing inertials.

    Raises:
        ModelError: the text is not XML.
    """
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as err:
        raise ModelError(f"URDF is not valid XML ({err}); pass a well-formed URDF file") from err
    children = {el.get("link") for el in root.iter("child")}
    structure = link_joints(root)
    warnings: list[str] = []
    repaired: dict[str, float] = {}
    for link in root.iter("link"):
        name = link.get("name", "?")
        if link.find("inertial") is None:
            # A massless root would make PyBullet's body static: it gets 1e-9 kg instead
            # (1e-10 of a 10 kg robot's weight), every other link exactly zero.
            root_link = name not in children
            mass, inertia = ("1e-9", "1e-12") if root_link else ("0", "0")
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "mass", value=mass)
            ET.SubElement(inertial, "inertia", ixx=inertia, ixy="0", ixz="0", iyy=inertia,
                          iyz="0", izz=inertia)
        change = _repair_inertia(link)
        if change > 0.0:
            repaired[name] = change
        missing: dict[str, list[str]] = {"visual": [], "collision": []}
        for tag in ("visual", "collision"):
            for element in list(link.findall(tag)):
                mesh = element.find("geometry/mesh")
                if mesh is None:
                    continue
                uri = mesh.get("filename", "")
                found = resolve_mesh(uri, base_dir, search_paths)
                if found is None:
                    link.remove(element)
                    missing[tag].append(uri)
                else:
                    mesh.set("filename", str(found))
        if missing["collision"]:
            warnings.append(_replace_collisions(link, structure, missing["collision"]))
        for uri in missing["visual"]:
            warnings.append(f"link {name}: visual mesh {uri!r} not found, dropped (no effect on "
                            "the simulation)")
    if repaired:
        worst = max(repaired, key=lambda k: repaired[k])
        warnings.insert(0, (
            f"link(s) {', '.join(repaired)}: principal moments of inertia that violate the "
            "triangle inequality (PyBullet would set them to zero) are simulated and recorded "
            f"as the nearest physical ones (largest change {repaired[worst]:.3g} kg·m², on "
            f"{worst})"))
    return PreparedUrdf(ET.tostring(root, encoding="unicode"), tuple(warnings))


def _replace_collisions(link: ET.Element, structure: dict[str, LinkJoints],
                        uris: Sequence[str]) -> str:
    """Give ``link`` a stand-in when the meshes ``uris`` (removed) were its only collision
    shapes; the warning that names them and what replaced them."""
    name = link.get("name", "?")
    rest = len(link.findall("collision"))
    if rest:
        replaced = f"its {rest} other collision shape(s)"
    else:
        found = stand_in(link, structure[name])
        if found is None:
            replaced = "nothing (no visual primitive, no mass to size a stand-in from)"
        else:
            link.extend(found.collisions)
            replaced = found.description
    meshes = ", ".join(repr(uri) for uri in uris)
    plural = "es" if len(uris) > 1 else ""
    return (f"link {name}: collision mesh{plural} {meshes} not found, replaced by {replaced}; "
            "add its folder with --mesh-path or ROS_PACKAGE_PATH")


def strip_unresolved_meshes(
    urdf_text: str, base_dir: Path | None = None, search_paths: Sequence[Path] = ()
) -> str:
    """The text of :func:`prepare_urdf` (warnings discarded)."""
    return prepare_urdf(urdf_text, base_dir, search_paths).text
