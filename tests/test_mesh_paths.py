"""legid.mesh_paths: ROS-style mesh resolution inside allowed roots only."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

from robot_files import example_robot_data

from legid.mesh_paths import resolve_mesh, search_paths_from_environment


def _package(root: Path, name: str) -> Path:
    """A ROS package: NAME/urdf/robot.urdf, NAME/meshes/leg.stl, NAME/package.xml."""
    pkg = root / name
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    (pkg / "package.xml").write_text("<package/>")
    (pkg / "meshes" / "leg.stl").write_bytes(b"solid leg\nendsolid leg\n")
    return pkg


def test_package_uri_next_to_the_urdf(tmp_path: Path) -> None:
    pkg = _package(tmp_path, "dog_description")
    found = resolve_mesh("package://dog_description/meshes/leg.stl", pkg / "urdf", [])
    assert found == (pkg / "meshes" / "leg.stl").resolve()


def test_relative_path_next_to_the_urdf(tmp_path: Path) -> None:
    pkg = _package(tmp_path, "dog_description")
    found = resolve_mesh("../meshes/leg.stl", pkg / "urdf", [])
    assert found == (pkg / "meshes" / "leg.stl").resolve()


def test_package_uri_from_search_paths_and_the_environment(tmp_path: Path) -> None:
    pkg = _package(tmp_path / "ws" / "src", "dog_description")
    uri = "package://dog_description/meshes/leg.stl"
    assert resolve_mesh(uri, None, []) is None  # a URDF from a log, no search path
    assert resolve_mesh(uri, None, [tmp_path / "ws" / "src"]) == (pkg / "meshes/leg.stl").resolve()
    env = {"ROS_PACKAGE_PATH": f"/nonexistent{os.pathsep}{tmp_path / 'ws' / 'src'}"}
    assert resolve_mesh(uri, None, search_paths_from_environment(env)) is not None
    # ROS 2: <prefix>/share/<package>
    share = _package(tmp_path / "install" / "share", "arm_description")
    env = {"AMENT_PREFIX_PATH": str(tmp_path / "install")}
    uri2 = "package://arm_description/meshes/leg.stl"
    assert resolve_mesh(uri2, None, search_paths_from_environment(env)) == (
        share / "meshes/leg.stl").resolve()


def test_every_example_robot_data_mesh_resolves() -> None:
    for urdf in (example_robot_data("solo_description/robots/solo12.urdf"),
                 example_robot_data("bolt_description/robots/bolt.urdf")):
        uris = {m.get("filename", "") for m in ET.parse(urdf).getroot().iter("mesh")}
        assert uris
        missing = [u for u in uris if resolve_mesh(u, urdf.parent, []) is None]
        assert not missing, (urdf.name, missing[:3])


def test_files_outside_the_allowed_roots_are_refused(tmp_path: Path) -> None:
    pkg = _package(tmp_path, "dog_description")
    outside = tmp_path / "secret.stl"
    outside.write_bytes(b"solid s\nendsolid s\n")
    urdf_dir = pkg / "urdf"
    for uri in ("/etc/passwd", "file:///etc/passwd", str(outside), f"file://{outside}",
                "../../secret.stl", "package://dog_description/../secret.stl",
                "package://etc/passwd", "/dev/null", "/dev/zero"):
        assert resolve_mesh(uri, urdf_dir, []) is None, uri


def test_device_files_links_out_and_other_types_are_refused(tmp_path: Path) -> None:
    pkg = _package(tmp_path, "dog_description")
    meshes = pkg / "meshes"
    (meshes / "null.stl").symlink_to("/dev/null")
    (meshes / "escape.stl").symlink_to(tmp_path)
    (meshes / "notes.txt").write_text("not a mesh")
    os.mkfifo(meshes / "pipe.stl")
    (meshes / "inside.stl").symlink_to(meshes / "leg.stl")
    urdf_dir = pkg / "urdf"
    for name in ("null.stl", "escape.stl", "notes.txt", "pipe.stl"):
        assert resolve_mesh(f"package://dog_description/meshes/{name}", urdf_dir, []) is None
    assert resolve_mesh("../meshes/inside.stl", urdf_dir, []) == (meshes / "leg.stl").resolve()
    assert resolve_mesh("../meshes/LEG.STL", urdf_dir, []) is None  # no such file


def test_absolute_paths_inside_a_search_path_are_kept(tmp_path: Path) -> None:
    pkg = _package(tmp_path, "dog_description")
    leg = pkg / "meshes" / "leg.stl"
    assert resolve_mesh(str(leg), None, []) is None
    assert resolve_mesh(str(leg), None, [pkg]) == leg.resolve()
    assert resolve_mesh(f"file://{leg}", pkg / "urdf", []) == leg.resolve()
