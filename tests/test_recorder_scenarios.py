"""Scenario outputs against physics and independent references (pinocchio, the URDF, the paper)."""

from __future__ import annotations

import functools
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet_data
import pytest
from scipy.spatial.transform import Rotation

from legid import schema
from legid.schema import STANDARD_GRAVITY
from recorder.scenarios import PAPER16_URDF, ScenarioConfig, SimulationResult, simulate

EXTERNAL = Path(__file__).resolve().parents[2] / "shared" / "external"
G = STANDARD_GRAVITY  # [m/s²] the simulator's gravity
MASS_TOL = 1e-9  # [kg] masses are written with 12 significant digits
LIMIT_MARGIN = 0.3  # [rad] paper16's Table II motion stays this far inside every limit
# Shake: the body follows its target through a stiff constraint; measured tracking error of the
# IMU signals is 0.2-0.3 % of their RMS (docs/recorder.md); 2 % still catches a wrong frame or a
# missing lever arm (errors of 10-100 %).
SHAKE_REL_TOL = 0.02


@functools.cache
def _run(scenario: str, profile: str = "ideal", seed: int = 1, duration: float = 1.0,
         urdf: str | None = None) -> SimulationResult:
    return simulate(ScenarioConfig(scenario=scenario, profile=profile, seed=seed,
                                   duration_s=duration, urdf=Path(urdf) if urdf else None))


def test_truth_equals_pinocchio_dynamic_parameters_of_the_urdf() -> None:
    result = _run("hang")
    truth = json.loads(result.truth[schema.TRUTH_PARAMETERS])
    assert result.truth[schema.TRUTH_FRAME] == "joint"
    model = pin.buildModelFromXML(result.urdf)
    child = {j.get("name"): j.find("child").get("link")  # type: ignore[union-attr]
             for j in ET.fromstring(result.urdf).iter("joint")}
    for j in range(1, model.njoints):
        link = child[model.names[j]]
        expected = model.inertias[j].toDynamicParameters()
        got = [truth[f"{link}.{s}"] for s in schema.INERTIAL_PARAMETER_SUFFIXES]
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
        assert truth[f"{model.names[j]}.fv"] == 1.0 and truth[f"{model.names[j]}.fc"] == 1.0
        assert truth[f"{model.names[j]}.fo"] == 0.0


def test_paper16_masses_match_the_paper() -> None:
    model = pin.buildModelFromXML(PAPER16_URDF.read_text())
    total = sum(inertia.mass for inertia in model.inertias)
    assert abs(total - 136.68) < MASS_TOL  # paper §4
    for limb in ("LF", "RF", "LH", "RH"):
        mass = sum(model.inertias[j].mass for j in range(1, model.njoints)
                   if model.names[j].startswith(limb + "_"))
        assert abs(mass - 14.04) < MASS_TOL


def test_every_link_is_physically_consistent() -> None:
    root = ET.fromstring(PAPER16_URDF.read_text())
    for link in root.iter("link"):
        el = link.find("inertial/inertia")
        assert el is not None
        v = {k: float(el.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        inertia = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                            [v["ixz"], v["iyz"], v["izz"]]])
        principal = np.linalg.eigvalsh(inertia)
        assert principal.min() > 0
        a, b, c = principal
        assert a + b >= c and b + c >= a and a + c >= b
        off_diagonal = abs(v["ixy"]) + abs(v["ixz"]) + abs(v["iyz"])
        assert off_diagonal > 0 or link.get("name") == "imu"  # generic inertias


@pytest.mark.parametrize("scenario", ["hang", "shake"])
def test_table_ii_motion_stays_inside_the_joint_limits(scenario: str) -> None:
    result = _run(scenario, duration=4.0)
    model = pin.buildModelFromXML(result.urdf)
    for j, name in enumerate(result.joints.names):
        jid = model.getJointId(name)
        lower = model.lowerPositionLimit[model.joints[jid].idx_q]
        upper = model.upperPositionLimit[model.joints[jid].idx_q]
        assert result.q[:, j].min() > lower + LIMIT_MARGIN, name
        assert result.q[:, j].max() < upper - LIMIT_MARGIN, name
        assert np.ptp(result.q[:, j]) > 0.3, f"{name} barely moves"  # rich motion


def test_shake_imu_agrees_with_the_prescribed_motion() -> None:
    result = _run("shake", duration=2.0)
    dt = 1e-3
    rot, p = result.prescribed_rotation, result.prescribed_position
    r_imu = np.array([0.10, 0.0, 0.05])  # paper16's IMU offset (make_paper16.IMU_XYZ)
    p_imu = p + np.einsum("nij,j->ni", rot, r_imu)
    accel = (p_imu[2:] - 2 * p_imu[1:-1] + p_imu[:-2]) / dt**2
    f_expected = np.einsum("nji,nj->ni", rot[1:-1], accel - np.array([0.0, 0.0, -G]))
    relative = np.einsum("nji,njk->nik", rot[:-2], rot[2:])
    w_expected = Rotation.from_matrix(relative).as_rotvec() / (2 * dt)
    for got, expected in ((result.specific_force[1:-1], f_expected),
                          (result.omega[1:-1], w_expected)):
        err = np.sqrt(np.mean((got - expected) ** 2, axis=0))
        scale = np.sqrt(np.mean((expected - expected.mean(axis=0)) ** 2, axis=0))
        assert np.all(err < SHAKE_REL_TOL * scale)


def test_same_seed_same_realistic_data_and_different_seed_differs() -> None:
    a = _run("hang", "realistic", 7, 0.2)
    b = simulate(ScenarioConfig(profile="realistic", seed=7, duration_s=0.2))
    c = _run("hang", "realistic", 8, 0.2)
    assert a.joints.effort is not None and b.joints.effort is not None
    assert c.joints.effort is not None
    np.testing.assert_array_equal(a.joints.effort, b.joints.effort)
    np.testing.assert_array_equal(a.imu.linear_acceleration, b.imu.linear_acceleration)
    assert not np.array_equal(a.joints.effort, c.joints.effort)


def test_realistic_profile_quantises_positions_to_19_bits() -> None:
    result = _run("hang", "realistic", 1, 0.2)
    lsb = 2 * np.pi / 2**19  # 19-bit absolute encoder (docs/sensors.md)
    counts = result.joints.position / lsb
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    assert np.max(np.abs(result.joints.position - result.q)) <= lsb / 2 + 1e-12


def test_metadata_describes_the_limbs() -> None:
    meta = _run("hang").metadata
    limbs = json.loads(meta[schema.META_LIMBS])
    assert limbs["LF"] == ["LF_HAA", "LF_HFE", "LF_KFE", "LF_AFE"]
    assert json.loads(meta[schema.META_FEET])["RH"] == "RH_FOOT"
    assert meta[schema.META_IMU_LINK] == "imu" and meta[schema.META_BASE_LINK] == "base"
    assert all(isinstance(v, str) for v in meta.values())


def _urdf_robots() -> list[str]:
    robots = [str(Path(pybullet_data.getDataPath()) / "a1" / "a1.urdf")]
    unitree = EXTERNAL / "unitree-urdfs" / "go2w_description.urdf"
    if unitree.is_file():
        robots.append(str(unitree))
    return robots


@pytest.mark.parametrize("urdf", _urdf_robots())
def test_other_robot_records_inside_its_limits_and_closes(urdf: str) -> None:
    from test_recorder_physics import CLOSURE_TOL, closure_error

    result = _run("shake", duration=0.5, urdf=urdf)
    assert len(json.loads(result.metadata[schema.META_LIMBS])) == 4
    model = pin.buildModelFromXML(result.urdf)
    for j, name in enumerate(result.joints.names):
        idx = model.joints[model.getJointId(name)].idx_q
        lower, upper = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
        if upper > lower and np.isfinite(upper - lower) and upper - lower < 100:
            assert lower < result.q[:, j].min() and result.q[:, j].max() < upper, name
        assert np.ptp(result.q[:, j]) > 0.05, f"{name} barely moves"
    assert np.median(closure_error(result)) < CLOSURE_TOL


def test_imu_orientation_follows_the_body() -> None:
    result = _run("shake", duration=2.0)
    assert result.imu.orientation_xyzw is not None
    measured = Rotation.from_quat(result.imu.orientation_xyzw)  # scipy uses (x, y, z, w) too
    prescribed = Rotation.from_matrix(result.prescribed_rotation)
    angle = (measured.inv() * prescribed).magnitude()
    # [rad] constraint tracking; a swapped quaternion convention gives errors of order 1 rad.
    assert angle.max() < 2e-3
    assert np.ptp(prescribed.as_rotvec(), axis=0).min() > 0.05  # the body did rotate
