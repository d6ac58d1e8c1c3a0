"""Issue 15 item 4: a link whose collision meshes are not found gets a primitive that stands in
for it, sized from its inertia, and the warning says which (with its dimensions).

The expected sizes come from pinocchio's inertia of a solid box, cylinder and sphere
(``pin.Inertia.FromBox``, ``FromCylinder``, ``FromSphere``): a link given the inertia of a
solid shape must get that shape back, so the stand-in's own inertia (pinocchio's, from the
stand-in's dimensions and pose) is the link's.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from robot_files import UNITREE, robot_file

from legid.io import read_recording
from legid.model import RobotModel
from recorder.cli import main as record_cli
from recorder.rotations import rpy_to_matrix
from recorder.sim import GRAVITY
from recorder.urdf_prep import prepare_urdf

B2W = UNITREE / "b2w_description.urdf"
MESH = '<collision><geometry><mesh filename="package://gone/meshes/{0}.stl"/></geometry></collision>'
COM = np.array([0.01, -0.02, -0.15])
RPY = np.array([0.3, -0.4, 0.7])


def _inertial(mass: float, inertia: pin.Inertia | np.ndarray, com: np.ndarray, rpy: np.ndarray
              ) -> str:
    tensor = np.asarray(getattr(inertia, "inertia", inertia))
    xx, xy, xz, yy, yz, zz = (float(tensor[i, j]) for i, j in
                              ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)))
    return (f'<inertial><origin xyz="{" ".join(map(repr, com.tolist()))}" '
            f'rpy="{" ".join(map(repr, rpy.tolist()))}"/><mass value="{mass!r}"/>'
            f'<inertia ixx="{xx!r}" ixy="{xy!r}" ixz="{xz!r}" iyy="{yy!r}" iyz="{yz!r}" '
            f'izz="{zz!r}"/></inertial>')


def _robot(body: str, leg: str, foot: str, wheel: bool = False) -> str:
    """A one-leg robot: body -> (revolute, y) leg -> (fixed or continuous, y) foot at 0.3 m."""
    kind = "continuous" if wheel else "fixed"
    return (f'<robot name="r"><link name="body">{body}</link><link name="leg">{leg}</link>'
            f'<link name="foot">{foot}</link>'
            '<joint name="hip" type="revolute"><parent link="body"/><child link="leg"/>'
            '<origin xyz="0.2 0 0"/><axis xyz="0 1 0"/>'
            '<limit lower="-1" upper="1" effort="10" velocity="10"/></joint>'
            f'<joint name="ankle" type="{kind}"><parent link="leg"/><child link="foot"/>'
            '<origin xyz="0 0 -0.3"/><axis xyz="0 1 0"/></joint></robot>')


def _collision(text: str, link: str) -> tuple[str, dict[str, str], np.ndarray, np.ndarray]:
    """The only collision of ``link``: shape, its attributes, origin xyz and rotation."""
    element = ET.fromstring(text).find(f"link[@name='{link}']")
    assert element is not None
    collisions = element.findall("collision")
    assert len(collisions) == 1
    origin = collisions[0].find("origin")
    geometry = collisions[0].find("geometry")
    assert origin is not None and geometry is not None
    shape = geometry[0]
    xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    rotation = rpy_to_matrix(np.array([float(v) for v in origin.get("rpy", "0 0 0").split()]))
    return shape.tag, dict(shape.attrib), xyz, rotation


def _rotated(inertia: pin.Inertia, rotation: np.ndarray) -> np.ndarray:
    return np.asarray(rotation @ inertia.inertia @ rotation.T)


def test_a_body_gets_the_box_of_its_inertia_at_its_centre_of_mass() -> None:
    mass, sides = 3.0, (0.5, 0.2, 0.1)
    body = _inertial(mass, pin.Inertia.FromBox(mass, *sides), COM, RPY) + MESH.format("body")
    prepared = prepare_urdf(_robot(body, "", ""), None)
    shape, attrib, xyz, rotation = _collision(prepared.text, "body")
    assert shape == "box"
    found = [float(v) for v in attrib["size"].split()]
    np.testing.assert_allclose(sorted(found), sorted(sides), rtol=1e-9)
    np.testing.assert_allclose(xyz, COM, atol=1e-12)
    # the stand-in's inertia, from its own size and pose, is the link's
    np.testing.assert_allclose(
        _rotated(pin.Inertia.FromBox(mass, *found), rotation),
        _rotated(pin.Inertia.FromBox(mass, *sides), rpy_to_matrix(RPY)), atol=1e-12)
    (warning,) = prepared.warnings
    assert warning.startswith("link body: collision mesh 'package://gone/meshes/body.stl' "
                              "not found, replaced by a box (0.500×0.200×0.100 m)")


def test_a_wheel_gets_the_cylinder_of_its_inertia_about_its_axis() -> None:
    mass, radius, width = 1.1, 0.12, 0.05
    # the wheel's axis is the joint's (y); its centre of mass 5 cm out along it, 1 mm off
    cylinder = pin.Inertia.FromCylinder(mass, radius, width)  # axis z
    about_y = rpy_to_matrix(np.array([np.pi / 2, 0.0, 0.0]))
    com = np.array([0.0, 0.05, 0.0])
    foot = _inertial(mass, _rotated(cylinder, about_y), com + np.array([0.001, 0.0, 0.0]),
                     np.zeros(3)) + MESH.format("wheel")
    prepared = prepare_urdf(_robot("", "", foot, wheel=True), None)
    shape, attrib, xyz, rotation = _collision(prepared.text, "foot")
    assert shape == "cylinder"
    assert float(attrib["radius"]) == pytest.approx(radius, rel=1e-9)
    assert float(attrib["length"]) == pytest.approx(width, rel=1e-9)
    np.testing.assert_allclose(xyz, com, atol=1e-12)  # on the axle
    np.testing.assert_allclose(np.abs(rotation[:, 2]), [0.0, 1.0, 0.0], atol=1e-12)
    assert "a cylinder (r 0.120 m, length 0.050 m) about the wheel's axis" in prepared.warnings[0]


def test_a_foot_gets_the_sphere_of_its_inertia() -> None:
    mass, radius = 0.05, 0.02
    foot = _inertial(mass, pin.Inertia.FromSphere(mass, radius), np.array([0.0, 0.0, 0.001]),
                     np.zeros(3)) + MESH.format("foot")
    prepared = prepare_urdf(_robot("", "", foot), None)
    shape, attrib, xyz, _ = _collision(prepared.text, "foot")
    assert shape == "sphere"
    assert float(attrib["radius"]) == pytest.approx(radius, rel=1e-9)
    np.testing.assert_allclose(xyz, [0.0, 0.0, 0.001], atol=1e-12)
    # the recorder's contact model takes it for the foot's sphere
    sphere = RobotModel.from_urdf(prepared.text)
    assert sphere.limbs and sphere.foot_sphere(sphere.limbs[0].name).radius == pytest.approx(
        radius, rel=1e-9)


def test_a_leg_link_gets_a_cylinder_that_ends_at_its_child_joint() -> None:
    """Not the inertia-equivalent box: a shank whose mass sits at its ends has a box longer than
    itself, which would reach past the foot (a solid cylinder's length is sqrt(12 I/m - 3 r^2);
    here 0.42 m for a 0.3 m shank)."""
    mass, radius = 0.4, 0.015
    shank = pin.Inertia.FromCylinder(mass, radius, 0.3)
    heavy_ends = shank.inertia + np.diag([1, 1, 0]) * mass * 0.0075  # 2 lumps at ±0.15 m
    leg = _inertial(mass, heavy_ends, np.array([0.0, 0.0, -0.15]), np.zeros(3)) + MESH.format("leg")
    prepared = prepare_urdf(_robot("", leg, ""), None)
    shape, attrib, xyz, rotation = _collision(prepared.text, "leg")
    assert shape == "cylinder"
    assert float(attrib["length"]) == pytest.approx(0.3, rel=1e-12)  # origin to the ankle
    assert float(attrib["radius"]) == pytest.approx(radius, rel=1e-9)  # from I_zz = m r²/2
    np.testing.assert_allclose(xyz, [0.0, 0.0, -0.15], atol=1e-12)
    np.testing.assert_allclose(np.abs(rotation[:, 2]), [0.0, 0.0, 1.0], atol=1e-12)
    assert "joint ankle" in prepared.warnings[0]


def test_a_visual_primitive_is_preferred_and_a_massless_link_gets_nothing() -> None:
    visual = ('<visual><origin xyz="0 0 -0.1"/><geometry><box size="0.1 0.2 0.3"/></geometry>'
              '</visual>')
    leg = _inertial(1.0, np.eye(3) * 0.01, np.zeros(3), np.zeros(3)) + visual + MESH.format("a")
    prepared = prepare_urdf(_robot("", leg, MESH.format("b")), None)
    shape, attrib, xyz, _ = _collision(prepared.text, "leg")
    assert (shape, attrib["size"]) == ("box", "0.1 0.2 0.3")
    np.testing.assert_allclose(xyz, [0.0, 0.0, -0.1])
    leg_warning, foot_warning = prepared.warnings
    assert "replaced by its visual box (size 0.1 0.2 0.3)" in leg_warning
    assert "foot" in foot_warning and "replaced by nothing" in foot_warning


def test_a_malformed_axis_leaves_the_link_without_a_stand_in() -> None:
    foot = _inertial(0.05, np.eye(3) * 1e-5, np.zeros(3), np.zeros(3)) + MESH.format("foot")
    text = _robot("", "", foot, wheel=True).replace('<axis xyz="0 1 0"/></joint></robot>',
                                                   '<axis xyz="0 1"/></joint></robot>')
    (warning,) = prepare_urdf(text, None).warnings
    assert "replaced by nothing" in warning


def test_collisions_do_not_change_a_hang(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """The body hangs fixed above no ground: B2-W with its stand-ins records the same joints as
    B2-W without any collision shape."""
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    text = robot_file(B2W).read_text(encoding="utf-8")
    bare = ET.fromstring(text)
    for link in bare.iter("link"):
        for collision in link.findall("collision"):
            link.remove(collision)
    (tmp_path / "bare.urdf").write_text(ET.tostring(bare, encoding="unicode"), encoding="utf-8")
    logs = []
    for urdf in (robot_file(B2W), tmp_path / "bare.urdf"):
        out = tmp_path / f"{urdf.stem}.mcap"
        assert record_cli(["--urdf", str(urdf), "--duration", "0.3", "--profile", "realistic",
                           "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
        logs.append(read_recording(out))
    with_standins, without = logs
    assert "replaced by a cylinder" in capsys.readouterr().err
    for field in ("position", "velocity", "effort"):
        np.testing.assert_array_equal(getattr(with_standins.joints, field),
                                      getattr(without.joints, field))


@pytest.mark.slow
def test_b2w_without_its_meshes_trots_on_its_stand_ins_and_the_contacts_carry_its_weight(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Before: "leg FL: none of the links moved by its last two joints collides with anything"
    (its shanks and wheels are meshes only, which the shared folder does not hold)."""
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    urdf = robot_file(B2W)
    out = tmp_path / "trot.mcap"
    code = record_cli(["--urdf", str(urdf), "--scenario", "trot", "--duration", "3.5",
                       "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0, err
    warnings = [line for line in err.splitlines() if "collision mesh" in line]
    assert len(warnings) == 8  # 4 calves, 4 wheels
    assert sum("about the wheel's axis" in w for w in warnings) == 4
    recording = read_recording(out)
    model = RobotModel.from_urdf(urdf.read_text(encoding="utf-8")).free_flyer_model()
    weight = float(sum(i.mass for i in model.inertias)) * GRAVITY
    total = sum(w.force[:, 2] for w in recording.contacts.values())
    assert abs(float(np.mean(total)) / weight - 1.0) < 0.03
    assert sorted(recording.contacts) == ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]
