"""Tests of legid.model: limb discovery, IMU placement and standard parameters.

Expected values come from the URDF texts themselves (parsed here with ElementTree, with the
parallel-axis theorem done in numpy), never from the model under test.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from legid.errors import ModelError, OptionError
from legid.model import RobotModel
from legid.urdf import MAX_TREE_DEPTH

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
    with pytest.raises(OptionError, match=r"no-such\.urdf") as info:
        RobotModel.from_urdf_file(ROOT / "no-such.urdf")
    assert info.value.option == "urdf"


# ---------------------------------------------------------------- damaged and hostile URDFs
def _chain_with(extra: str) -> str:
    """CHAIN with more elements (links, joints) before its closing tag."""
    return CHAIN.format(imu_parent="body").replace("</robot>", extra + "</robot>")


_FIXED = ('<joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
          "</joint>")


def test_fixed_cycle_apart_from_the_root_is_refused() -> None:
    """Two links fixed to each other but to nothing else: it hung (a loop in the carrier walk)."""
    urdf = _chain_with('<link name="p"/><link name="q"/>'
                       + _FIXED.format(name="pq", parent="p", child="q")
                       + _FIXED.format(name="qp", parent="q", child="p"))
    with pytest.raises(ModelError, match=r"links \['p', 'q'\] are not connected to the root"):
        RobotModel.from_urdf(urdf)


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        ('<link name="c"/>' + _FIXED.format(name="x", parent="a", child="c")
         + _FIXED.format(name="y", parent="b", child="c"), "child of two joints"),
        (_FIXED.format(name="x", parent="b", child="ghost"), "child link 'ghost' is not a <link>"),
        ('<link name="a"/>', "link name 'a' appears twice"),
        ('<link name="c"/>' + _FIXED.format(name="elbow", parent="b", child="c"),
         "joint name 'elbow' appears twice"),
        ('<link name="island"/>', "several disconnected parts"),
        (_FIXED.format(name="loop", parent="b", child="body"), "the joints form a cycle"),
    ],
)
def test_descriptions_that_are_not_trees_are_refused(extra: str, fragment: str) -> None:
    with pytest.raises(ModelError, match=fragment):
        RobotModel.from_urdf(_chain_with(extra))


def _deep_chain(n: int) -> str:
    links = ['<robot name="deep"><link name="l0"/>']
    for i in range(1, n + 1):
        links.append(f'<link name="l{i}">{_INERTIAL.format(m=0.1, i=1e-4)}</link>'
                     f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/>'
                     f'<child link="l{i}"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>{_LIMIT}'
                     "</joint>")
    return "".join(links) + "</robot>"


def test_absurdly_deep_chain_is_refused_before_pinocchio() -> None:
    """pinocchio 4.1 segfaults (exit 139) on a URDF chain 5,000 links deep."""
    with pytest.raises(ModelError, match=f"more than {MAX_TREE_DEPTH} links deep"):
        RobotModel.from_urdf(_deep_chain(5000))
    assert len(RobotModel.from_urdf(_deep_chain(100)).joint_names) == 100


def test_zero_joint_axis_is_refused_and_a_long_one_accepted() -> None:
    with pytest.raises(ModelError, match="joint 'elbow' has the axis '0 0 0'"):
        RobotModel.from_urdf(CHAIN.format(imu_parent="body").replace(
            '<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>'))
    with pytest.raises(ModelError, match="axis of URDF joint 'elbow' is 'nan 1 0'"):
        RobotModel.from_urdf(CHAIN.format(imu_parent="body").replace(
            '<axis xyz="0 1 0"/>', '<axis xyz="nan 1 0"/>'))
    # pinocchio normalizes the axis: (0, 2, 0) is the y axis, as the URDF spec's unit vector.
    long = RobotModel.from_urdf(CHAIN.format(imu_parent="body").replace(
        '<axis xyz="0 1 0"/>', '<axis xyz="0 2 0"/>'))
    assert long.joint_names == ("shoulder", "elbow")


def _with_inertial_of_b(inertial: str) -> str:
    return CHAIN.format(imu_parent="body").replace(
        f'<link name="b">{_INERTIAL.format(m=1, i=0.1)}</link>',
        f'<link name="b">{inertial}</link>')


def _inertia(m: float, xx: float, yy: float, zz: float, xy: float = 0.0) -> str:
    return (f'<inertial><mass value="{m}"/><inertia ixx="{xx}" ixy="{xy}" ixz="0" iyy="{yy}" '
            f'iyz="0" izz="{zz}"/></inertial>')


@pytest.mark.parametrize(
    ("inertial", "fragment"),
    [
        (_inertia(-1, 0.1, 0.1, 0.1), "link 'b' has a negative mass"),
        (_inertia(1, 0.1, 0.1, -0.1), "link 'b' has an inertia with a negative principal moment"),
        # Positive diagonal, but not positive definite: eigenvalues 0.1 ± 0.3.
        (_inertia(1, 0.1, 0.1, 0.1, xy=0.3), "negative principal moment"),
        (_inertia(1, 0.1, 0.1, float("inf")), "izz of URDF link 'b' is 'inf'"),
    ],
)
def test_inertials_no_body_has_are_refused(inertial: str, fragment: str) -> None:
    with pytest.raises(ModelError, match=fragment):
        RobotModel.from_urdf(_with_inertial_of_b(inertial))


def test_inconsistent_inertias_are_warnings_and_massless_frames_are_fine() -> None:
    # Izz > Ixx + Iyy: the triangle inequality fails (real CAD exports do this, see below).
    model = RobotModel.from_urdf(_with_inertial_of_b(_inertia(1, 0.1, 0.1, 0.3)))
    assert len(model.warnings) == 1
    assert "link 'b'" in model.warnings[0] and "triangle inequality" in model.warnings[0]
    assert model.standard_parameters()["b.I_zz"] > 0
    # A massless, inertia-free link (a frame) is a legitimate body.
    massless = RobotModel.from_urdf(_with_inertial_of_b(_inertia(0, 0, 0, 0)))
    assert massless.warnings == ()
    assert massless.standard_parameters()["b.m"] == 0.0


def test_real_urdfs_with_cad_inertia_errors_still_load() -> None:
    """pybullet_data's mini cheetah: its thighs violate the triangle inequality by 2 %."""
    pybullet_data = pytest.importorskip("pybullet_data")
    path = Path(pybullet_data.getDataPath()) / "mini_cheetah" / "mini_cheetah.urdf"
    model = RobotModel.from_urdf_file(path)
    assert len(model.limbs) == 4
    assert sorted(w.split("'")[1] for w in model.warnings) == [
        "thigh_fl", "thigh_fr", "thigh_hl", "thigh_hr"]


@pytest.mark.parametrize("name", sorted(p.name for p in UNITREE.glob("*.urdf")) or ["none"])
def test_unitree_urdfs_have_no_inertia_warnings(name: str) -> None:
    assert RobotModel.from_urdf_file(_unitree(name)).warnings == ()


def test_urdfdom_complaints_become_the_error_message(capfd: pytest.CaptureFixture[str]) -> None:
    """urdfdom prints 'Error:' lines on stderr; they belong in the one-line ModelError."""
    no_limit = CHAIN.format(imu_parent="body").replace(_LIMIT, "", 1)
    with pytest.raises(ModelError, match=r"pinocchio cannot build a model from the URDF: .*limit"):
        RobotModel.from_urdf(no_limit)
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "is a binary file"),
        ("<robot name='é'/>".encode("latin-1"), "is not UTF-8 text"),
    ],
)
def test_urdf_files_that_are_not_text_are_usage_errors(
    tmp_path: Path, content: bytes, fragment: str
) -> None:
    path = tmp_path / "robot.urdf"
    path.write_bytes(content)
    with pytest.raises(OptionError, match=fragment) as info:
        RobotModel.from_urdf_file(path)
    assert info.value.option == "urdf"


def test_urdf_path_that_is_a_fifo_or_folder_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "robot.urdf"
    os.mkfifo(fifo)
    with pytest.raises(OptionError, match="not a regular file"):
        RobotModel.from_urdf_file(fifo)
    with pytest.raises(OptionError, match="is a folder"):
        RobotModel.from_urdf_file(tmp_path)
