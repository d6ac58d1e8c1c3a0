"""A URDF's meshes reach the .rrd only from the places the user allowed: a hostile URDF (from a
log or a file) cannot copy /etc/passwd, a device, a FIFO or a file behind a symlink into it."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import pytest
import rerun as rr
from rrd_reading import read_chunks

from legid.diagnostics.robot import log_robot
from legid.io import read_recording
from legid.mesh_paths import resolve_mesh
from legid.recording import Recording

STL = (b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
       b"endloop\nendfacet\nendsolid t\n")
SECRETS = [Path("/etc/passwd"), Path("/etc/hostname")]


def _urdf(meshes: list[str]) -> str:
    """A one-link robot whose link has one visual per mesh reference."""
    visuals = "".join(
        f'<visual><geometry><mesh filename="{m}"/></geometry></visual>' for m in meshes)
    return (f'<robot name="r"><link name="base">{visuals}</link>'
            '<link name="leg"/><joint name="j" type="revolute"><parent link="base"/>'
            '<child link="leg"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" '
            'velocity="1"/></joint></robot>')


@pytest.fixture(scope="module")
def recording(short_hang: Path) -> Recording:
    return read_recording(short_hang)


@pytest.fixture()
def hostile(tmp_path: Path) -> tuple[Path, list[str]]:
    """A folder with one good mesh and traps, and the mesh references of a hostile URDF."""
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    (meshes / "good.stl").write_bytes(STL)
    os.mkfifo(meshes / "fifo.stl")  # opening it for reading would block forever
    (meshes / "passwd.stl").symlink_to("/etc/passwd")  # a link out of the root
    (meshes / "notes.txt").write_bytes(b"not a mesh")
    refs = ["/etc/passwd", "file:///etc/passwd", "../../../../../../../../etc/hostname",
            str(meshes / "fifo.stl"), "fifo.stl", "passwd.stl", "notes.txt", "/dev/zero",
            "package://etc/passwd", "http://example.com/x.stl", "good.stl"]
    return meshes, refs


def _blobs(rrd: Path) -> list[bytes]:
    blobs: list[bytes] = []
    for batches in read_chunks(rrd).values():
        for batch in batches:
            for name in batch.schema.names:
                if name.endswith(":blob"):
                    for value in batch.column(name).to_pylist():
                        if value is not None:
                            blobs += [bytes(v) for v in value]
    return blobs


def _write(tmp_path: Path, recording: Recording, urdf_path: str | None,
           mesh_paths: list[Path]) -> list[bytes]:
    out = tmp_path / "robot.rrd"
    rec = rr.RecordingStream("legid-test", send_properties=False)
    rec.save(out)
    log_robot(rec, recording, urdf_path, mesh_paths)
    rec.flush()
    rec.disconnect()
    data = out.read_bytes()
    for secret in SECRETS:
        if secret.exists() and secret.stat().st_size > 8:
            assert secret.read_bytes() not in data
    return _blobs(out)


def _secrets() -> list[bytes]:
    return [s.read_bytes() for s in SECRETS if s.exists()]


def test_a_log_urdf_gets_no_filesystem_mesh(tmp_path: Path, recording: Recording,
                                            hostile: tuple[Path, list[str]],
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    meshes, refs = hostile
    monkeypatch.chdir(meshes)  # relative references must not resolve against the working folder
    log = dataclasses.replace(recording, urdf=_urdf(refs))
    assert _write(tmp_path, log, None, []) == []


def test_a_search_path_allows_its_meshes_only(tmp_path: Path, recording: Recording,
                                              hostile: tuple[Path, list[str]]) -> None:
    meshes, refs = hostile
    log = dataclasses.replace(recording, urdf=_urdf(refs))
    blobs = _write(tmp_path, log, None, [meshes])
    assert blobs == [STL]  # the good mesh, once; nothing else
    assert not set(blobs) & set(_secrets())


def test_a_user_urdf_reads_its_own_package(tmp_path: Path, recording: Recording,
                                           hostile: tuple[Path, list[str]]) -> None:
    meshes, refs = hostile
    package = tmp_path / "robot_description"
    (package / "urdf").mkdir(parents=True)
    (package / "package.xml").write_text("<package><name>robot_description</name></package>")
    (package / "meshes").symlink_to(meshes, target_is_directory=True)
    (package / "meshes2").mkdir()
    (package / "meshes2" / "leg.STL").write_bytes(STL.replace(b"solid t", b"solid u"))
    urdf = package / "urdf" / "robot.urdf"
    urdf.write_text(_urdf([*refs, "../meshes/good.stl", "../meshes/fifo.stl", "../meshes2/leg.STL",
                           "package://robot_description/meshes2/leg.STL"]))
    blobs = _write(tmp_path, recording, str(urdf), [])
    # meshes/ links out of the package: even good.stl is refused; the package's own mesh loads.
    assert set(blobs) == {STL.replace(b"solid t", b"solid u")}  # two visuals name it


def test_resolver_refuses_every_trap(hostile: tuple[Path, list[str]]) -> None:
    meshes, refs = hostile
    allowed = {r: resolve_mesh(r, None, [meshes]) for r in refs}
    assert allowed.pop("good.stl") == (meshes / "good.stl").resolve()
    assert set(allowed.values()) == {None}
    assert resolve_mesh("package://meshes/good.stl", None, [meshes]) == (
        meshes / "good.stl").resolve()
    assert resolve_mesh("good.stl", None, []) is None
