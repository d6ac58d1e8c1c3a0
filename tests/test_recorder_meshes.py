"""Issue 15 item 4: the recorder finds ``package://`` and relative meshes as ROS tools do and
names every mesh it cannot find (and what replaced it)."""

from __future__ import annotations

from pathlib import Path

import pytest

from recorder.cli import main as record_cli
from recorder.scenarios import PAPER16_URDF
from recorder.urdf_prep import prepare_urdf

STL = "solid foot\n" + "".join(
    f"facet normal 0 0 1\nouter loop\nvertex {a}\nvertex {b}\nvertex {c}\nendloop\nendfacet\n"
    for a, b, c in [("0 0 0", "0.01 0 0", "0 0.01 0"), ("0 0 0", "0 0.01 0", "0 0 0.01")]
) + "endsolid foot\n"


def _robot_with_a_foot_mesh(folder: Path, uri: str) -> Path:
    """paper16 with a collision mesh ``uri`` on LF_FOOT, written to folder/urdf/robot.urdf."""
    text = PAPER16_URDF.read_text()
    mesh = f'<collision><geometry><mesh filename="{uri}"/></geometry></collision>'
    text = text.replace('<link name="LF_FOOT">', f'<link name="LF_FOOT">{mesh}', 1)
    (folder / "urdf").mkdir(parents=True)
    path = folder / "urdf" / "robot.urdf"
    path.write_text(text)
    return path


def _mesh_package(root: Path, name: str) -> Path:
    (root / name / "meshes").mkdir(parents=True)
    (root / name / "meshes" / "foot.stl").write_text(STL)
    return root / name


def test_package_meshes_next_to_the_urdf_are_used(tmp_path: Path) -> None:
    package = _mesh_package(tmp_path, "dog_description")
    urdf = _robot_with_a_foot_mesh(package, "package://dog_description/meshes/foot.stl")
    prepared = prepare_urdf(urdf.read_text(), urdf.parent)
    assert prepared.warnings == ()
    assert str((package / "meshes" / "foot.stl").resolve()) in prepared.text


@pytest.mark.parametrize("search", ["option", "environment"])
def test_a_mesh_path_or_ros_package_path_finds_the_mesh(
    search: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    _mesh_package(tmp_path / "ws", "dog_description")
    urdf = _robot_with_a_foot_mesh(tmp_path / "robot", "package://dog_description/meshes/foot.stl")
    extra = ["--mesh-path", str(tmp_path / "ws")] if search == "option" else []
    if search == "environment":
        monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ws"))
    out = tmp_path / "x.mcap"
    code = record_cli(["--urdf", str(urdf), "--duration", "0.05", "--excitation", "table2",
                       "--out", str(out), "--quiet", *extra])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "warning" not in err


def test_a_missing_mesh_is_named_with_what_replaced_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    outside = tmp_path / "elsewhere.stl"
    outside.write_text(STL)
    urdf = _robot_with_a_foot_mesh(tmp_path / "robot", "package://nowhere/meshes/foot.stl")
    text = urdf.read_text().replace(
        '<link name="RF_FOOT">',
        f'<link name="RF_FOOT"><collision><geometry><mesh filename="{outside}"/></geometry>'
        '</collision>', 1)
    urdf.write_text(text)
    out = tmp_path / "x.mcap"
    code = record_cli(["--urdf", str(urdf), "--duration", "0.05", "--excitation", "table2",
                       "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 0 and out.exists()
    warnings = [line for line in err if line.startswith("legid-record: warning: ")]
    assert len(warnings) == 2, err
    assert "LF_FOOT" in warnings[0] and "package://nowhere/meshes/foot.stl" in warnings[0]
    # an absolute path outside the URDF's package and the search paths is not read
    assert "RF_FOOT" in warnings[1] and str(outside) in warnings[1]
    assert all("replaced by" in w for w in warnings)
