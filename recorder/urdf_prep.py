"""Prepare a URDF for PyBullet without changing its dynamics as pinocchio reads them.

Mesh references are resolved with :func:`legid.mesh_paths.resolve_mesh` (``package://``, relative
and ``file://`` paths the way ROS tools do, inside the URDF's folder and package and the search
paths only) and made absolute; a ``<visual>`` or ``<collision>`` whose mesh is not found is
removed, and a warning names it and what replaces it. A link without ``<inertial>`` gets an
explicit zero one (the root 1e-9 kg, which PyBullet needs to let the body move): the URDF (and
pinocchio) mean massless, PyBullet would otherwise give it 1 kg and a unit inertia (Go1's root
``base``: a 14.1 kg robot for pinocchio's 13.1).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from legid.errors import ModelError
from legid.mesh_paths import resolve_mesh

__all__ = ["PreparedUrdf", "prepare_urdf", "strip_unresolved_meshes"]


@dataclass(frozen=True)
class PreparedUrdf:
    """A URDF ready for PyBullet.

    Attributes:
        text: the URDF with absolute mesh paths and the unresolved meshes removed.
        warnings: one line per mesh not found, naming the link, the element and what replaces
            it (the link's other collision shapes, or none).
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
    warnings: list[str] = []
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
        for uri in missing["collision"]:
            rest = len(link.findall("collision"))
            replaced = (f"its {rest} other collision shape(s)" if rest
                        else "nothing (the link collides with nothing)")
            warnings.append(f"link {name}: collision mesh {uri!r} not found, replaced by "
                            f"{replaced}; add its folder with --mesh-path or ROS_PACKAGE_PATH")
        for uri in missing["visual"]:
            warnings.append(f"link {name}: visual mesh {uri!r} not found, dropped (no effect on "
                            "the simulation)")
    return PreparedUrdf(ET.tostring(root, encoding="unicode"), tuple(warnings))


def strip_unresolved_meshes(
    urdf_text: str, base_dir: Path | None = None, search_paths: Sequence[Path] = ()
) -> str:
    """The text of :func:`prepare_urdf` (warnings discarded)."""
    return prepare_urdf(urdf_text, base_dir, search_paths).text
