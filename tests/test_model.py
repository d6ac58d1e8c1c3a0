"""Tests of legid.model: limb discovery, IMU placement and standard parameters.

Expected values come from the URDF texts themselves (parsed here with ElementTree, with the
parallel-axis theorem done in numpy), never from the model under test.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from legid.errors import ModelError
from legid.model import RobotModel

ROOT = Path(__file__).resolve().parents[1]
EXTERNAL = Path(__file__).resolve().parents[2] / "shared" / "external"
UNITREE = EXTERNAL / "unitree-urdfs"
PAPER16 = ROOT / "recorder" / "robots" / "paper16.urdf"
# Parameters are copied from the URDF's decimal text and combined by a few products: round-off.
ROUND_OFF = 1e-12


def _paper16() -> RobotModel:
    if not PAPER16.exists():
        pytest.skip("recorder/robots/paper16.urdf not generated yet")
    return RobotModel.from_urdf_file(PAPER16)


def _unitree(name: str) -> Path:
    path = UNITREE / name
    if not path.exists():
        pytest.skip(f"{path} absent (shared/external not beside the repository)")
    return path


@pytest.mark.parametrize(
    ("urdf", "n_joints", "imu"),
    [
        ("a2.urdf", 3, None),
        ("aliengo.urdf", 3, "imu_link"),
        ("as2.urdf", 3, None),
        ("b2_description.urdf", 3, "imu_link"),
        ("b2w_description.urdf", 4, "imu_link"),
        ("go1.urdf", 3, "imu_link"),
        ("go2_description.urdf", 3, "imu"),
        ("go2w_description.urdf", 4, "imu"),
    ],
)
def test_unitree_limbs_are_discovered_and_named_by_prefix(
    urdf: str, n_joints: int, imu: str | None
) -> None:
    model = RobotModel.from_urdf_file(_unitree(urdf))
    assert {limb.name for limb in model.limbs} == {"FL", "FR", "RL", "RR"}
    suffixes = ["hip_joint", "thigh_joint", "calf_joint", "foot_joint"][:n_joints]
    for limb in model.limbs:
        assert limb.joints == tuple(f"{limb.name}_{s}" for s in suffixes)
        assert limb.links[0] == f"{limb.name}_hip"
        assert limb.foot == f"{limb.name}_foot"
    assert model.imu_link == imu


def test_go2_imu_offset_is_the_urdf_joint_origin() -> None:
    path = _unitree("go2_description.urdf")
    tree = ET.parse(path).getroot()
    joint = next(j for j in tree.findall("joint") if j.find("child").get("link") == "imu")  # type: ignore[union-attr]
    xyz = np.array([float(x) for x in joint.find("origin").get("xyz").split()])  # type: ignore[union-attr]
    model = RobotModel.from_urdf_file(path)
    np.testing.assert_allclose(model.imu_position_in_base, xyz, atol=ROUND_OFF)
    np.testing.assert_allclose(model.imu_rotation_in_base, np.eye(3), atol=ROUND_OFF)


def test_as2_root_floating_joint_is_dropped() -> None:
    model = RobotModel.from_urdf_file(_unitree("as2.urdf"))
    assert model.base_link == "base_link"
    assert "floating_base_joint" not in model.joint_names
    assert len(model.joint_names) == 12


def test_laikago_from_pybullet_data() -> None:
    pybullet_data = pytest.importorskip("pybullet_data")
    folder = Path(pybullet_data.getDataPath()) / "laikago"
    model = RobotModel.from_urdf_file(folder / "laikago_toes.urdf")
    assert model.base_link == "chassis"
    assert {limb.name for limb in model.limbs} == {"FL", "FR", "RL", "RR"}
    for limb in model.limbs:
        assert limb.joints[0] == f"{limb.name}_hip_motor_2_chassis_joint"
        assert limb.links == (f"{limb.name}_hip_motor", f"{limb.name}_upper_leg",
                              f"{limb.name}_lower_leg")
        assert limb.foot == f"toe{limb.name}"


def test_paper16_limbs_imu_and_free_flyer() -> None:
    model = _paper16()
    assert {limb.name for limb in model.limbs} == {"LF", "RF", "LH", "RH"}
    for name in ("LF", "RF", "LH", "RH"):
        limb = model.limb(name)
        assert limb.joints == tuple(f"{name}_{j}" for j in ("HAA", "HFE", "KFE", "AFE"))
        assert limb.links == tuple(f"{name}_{k}" for k in ("HIP", "THIGH", "SHANK", "FOOT"))
    assert model.base_link == "base" and model.imu_link == "imu"
    np.testing.assert_allclose(model.imu_position_in_base, [0.1, 0.0, 0.05], atol=ROUND_OFF)
    assert model.free_flyer_model().nv == 6 + 16


def test_standard_parameters_follow_the_parallel_axis_theorem() -> None:
    """LF_THIGH: m, m·c and the inertia about the joint frame from the URDF's COM values."""
    model = _paper16()
    tree = ET.parse(PAPER16).getroot()
    link = next(el for el in tree.findall("link") if el.get("name") == "LF_THIGH")
    inertial = link.find("inertial")
    assert inertial is not None
    origin, mass_el, inertia = (inertial.find(t) for t in ("origin", "mass", "inertia"))
    assert origin is not None and mass_el is not None and inertia is not None
    assert origin.get("rpy", "0 0 0").split() == ["0", "0", "0"]
    c = np.array([float(x) for x in origin.get("xyz", "").split()])
    m = float(mass_el.get("value", ""))
    v = {k: float(inertia.get(k, "")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    i_com = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                      [v["ixz"], v["iyz"], v["izz"]]])
    i_joint = i_com + m * (c @ c * np.eye(3) - np.outer(c, c))
    params = model.standard_parameters()
    assert params["LF_THIGH.m"] == pytest.approx(m, abs=ROUND_OFF)
    for axis, value in zip("xyz", m * c, strict=True):
        assert params[f"LF_THIGH.mc_{axis}"] == pytest.approx(value, abs=ROUND_OFF)
    for name, (a, b) in {"I_xx": (0, 0), "I_xy": (0, 1), "I_yy": (1, 1), "I_xz": (0, 2),
                         "I_yz": (1, 2), "I_zz": (2, 2)}.items():
        assert params[f"LF_THIGH.{name}"] == pytest.approx(i_joint[a, b], abs=ROUND_OFF)
    for suffix in ("fv", "fc", "fo", "ia"):
        assert params[f"LF_HFE.{suffix}"] == 0.0
    assert len(params) == 16 * 14


def test_fixed_children_are_lumped_into_the_joint_body() -> None:
    """go1's FL_foot hangs on FL_calf by a fixed joint: FL_calf.m is the sum of both masses."""
    path = _unitree("go1.urdf")
    tree = ET.parse(path).getroot()
    masses = {el.get("name"): float(el.find("inertial/mass").get("value"))  # type: ignore[union-attr]
              for el in tree.findall("link") if el.find("inertial") is not None}
    params = RobotModel.from_urdf_file(path).standard_parameters()
    expected = masses["FL_calf"] + masses["FL_foot"]
    assert params["FL_calf.m"] == pytest.approx(expected, abs=ROUND_OFF)


_INERTIAL = '<inertial><mass value="{m}"/><inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" ' \
    'iyz="0" izz="{i}"/></inertial>'
_LIMIT = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'
CHAIN = (
    '<robot name="chain">'
    f'<link name="body">{_INERTIAL.format(m=2, i=1)}</link><link name="sensor"/>'
    '<joint name="sensor_mount" type="fixed"><parent link="{imu_parent}"/>'
    '<child link="sensor"/><origin xyz="0 0 0.1" rpy="0 0 0"/></joint>'
    f'<link name="a">{_INERTIAL.format(m=1, i=0.1)}</link>'
    f'<link name="b">{_INERTIAL.format(m=1, i=0.1)}</link>'
    '<joint name="shoulder" type="revolute"><parent link="body"/><child link="a"/>'
    f'<axis xyz="1 0 0"/>{_LIMIT}</joint>'
    '<joint name="elbow" type="revolute"><parent link="a"/><child link="b"/>'
    f'<origin xyz="0 0 -0.3"/><axis xyz="0 1 0"/>{_LIMIT}</joint>'
    "</robot>"
)


def test_single_chain_is_named_from_its_first_joint_and_overridable() -> None:
    model = RobotModel.from_urdf(CHAIN.format(imu_parent="body"), imu_link="sensor")
    assert [limb.name for limb in model.limbs] == ["shoulder"]
    assert model.limbs[0].joints == ("shoulder", "elbow")
    np.testing.assert_allclose(model.imu_position_in_base, [0, 0, 0.1], atol=ROUND_OFF)
    custom = RobotModel.from_urdf(CHAIN.format(imu_parent="body"), limbs={"arm": ["shoulder",
                                                                                  "elbow"]})
    assert custom.limb("arm").links == ("a", "b")


@pytest.mark.parametrize(
    ("kwargs", "imu_parent", "fragment"),
    [
        ({"limbs": {"arm": ["elbow"]}}, "body", "does not follow"),
        ({"limbs": {"arm": ["wrist"]}}, "body", "no movable joint"),
        ({"imu_link": "sensor"}, "b", "moved by joint"),
        ({"base_link": "a"}, "body", "moved by joint"),
        ({"imu_link": "camera"}, "body", "not in the URDF"),
    ],
)
def test_bad_limb_and_imu_definitions_raise_model_error(
    kwargs: dict[str, object], imu_parent: str, fragment: str
) -> None:
    with pytest.raises(ModelError, match=fragment):
        RobotModel.from_urdf(CHAIN.format(imu_parent=imu_parent), **kwargs)  # type: ignore[arg-type]


def test_invalid_xml_and_unknown_limb_raise_model_error() -> None:
    with pytest.raises(ModelError, match="not valid XML"):
        RobotModel.from_urdf("<robot><link name='a'>")
    model = RobotModel.from_urdf(CHAIN.format(imu_parent="body"))
    with pytest.raises(ModelError, match="no limb"):
        model.limb("LF")
    with pytest.raises(ModelError, match="cannot read URDF"):
        RobotModel.from_urdf_file(ROOT / "no-such.urdf")
