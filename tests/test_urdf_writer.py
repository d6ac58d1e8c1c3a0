"""The identified URDF: pinocchio's RNEA on it equals the consistent estimate's predictions, it
loads in PyBullet, lumped fixed links add up to the identified body, nothing else changes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet as pb
import pytest

import legid
from legid.errors import OutputError
from legid.identification import predict
from legid.identification.standard import StandardEstimate
from legid.io import read_recording
from legid.model import RobotModel
from legid.options import AnalysisOptions
from legid.regressors import BaseMotion, LimbRegressor
from legid.schema import STANDARD_GRAVITY
from legid.urdf_writer import identified_urdf, urdf_values, write_urdf

ROOT = Path(__file__).resolve().parents[1]
REALISTIC = ROOT / "recordings" / "paper16_hang_realistic.mcap"
GO2 = ROOT.parent / "shared" / "external" / "unitree-urdfs" / "go2_description.urdf"


@pytest.fixture(scope="module")
def estimate(tmp_path_factory: pytest.TempPathFactory
             ) -> tuple[RobotModel, LimbRegressor, StandardEstimate]:
    """``consistent`` through the pipeline, with a prior URDF whose LF_HIP is 20 % heavier."""
    recording = read_recording(REALISTIC)
    assert recording.urdf is not None
    original = RobotModel.from_urdf(recording.urdf).standard_parameters()
    hip = {n: 1.2 * v for n, v in original.items() if n.startswith("LF_HIP.")}
    prior = tmp_path_factory.mktemp("prior") / "prior.urdf"
    prior.write_text(identified_urdf(recording.urdf, hip, {}).text)
    analysis = legid.analyze(REALISTIC, AnalysisOptions(
        limbs=("LF",), methods=("consistent",), prior_urdf=str(prior)))
    limb = analysis.limbs["LF"]
    standard = limb.methods["consistent"].result.standard
    assert standard is not None
    return analysis.model, limb.dynamics.regressor, standard


def _written(tmp_path: Path, model: RobotModel, result: StandardEstimate) -> Path:
    inertial, terms = urdf_values(result.names, result.values)
    path = tmp_path / "identified.urdf"
    write_urdf(path, model.urdf, inertial, terms)
    return path


def test_rnea_on_written_urdf_equals_the_estimates_predictions(
    tmp_path: Path, estimate: tuple[RobotModel, LimbRegressor, StandardEstimate]
) -> None:
    model, regressor, result = estimate
    path = _written(tmp_path, model, result)
    written = pin.buildModelFromUrdf(str(path))
    written.gravity.linear = np.array([0.0, 0.0, -STANDARD_GRAVITY])
    data = written.createData()
    rng = np.random.default_rng(0)
    n_samples, limb = 50, regressor.limb
    q, dq, ddq = (rng.uniform(-a, a, (n_samples, 4)) for a in (1.5, 3.0, 20.0))
    up = model.imu_rotation_in_base.T @ np.array([0.0, 0.0, STANDARD_GRAVITY])
    rows = regressor.inverse_dynamics(q, dq, ddq, BaseMotion.fixed(n_samples, up))
    predicted = predict(rows, result.values)  # = W_b · K θ̂, the estimate's prediction
    index = [written.joints[written.getJointId(j)].idx_v for j in limb.joints]
    for k in range(n_samples):
        qk, vk, ak = (np.zeros(written.nv) for _ in range(3))
        qk[index], vk[index], ak[index] = q[k], dq[k], ddq[k]
        tau = pin.rnea(written, data, qk, vk, ak)[index]
        tau += written.damping[index] * dq[k] + written.friction[index] * np.sign(dq[k])
        np.testing.assert_allclose(tau, predicted[k], rtol=1e-10, atol=1e-10)


def test_written_urdf_loads_in_pybullet_and_keeps_the_rest(
    tmp_path: Path, estimate: tuple[RobotModel, LimbRegressor, StandardEstimate]
) -> None:
    model, regressor, result = estimate
    path = _written(tmp_path, model, result)
    text = path.read_text()
    original = model.urdf
    # Every other limb's inertial and every geometry is unchanged.
    for line in original.splitlines():
        if "RF_" in line or "geometry" in line:
            assert line.strip() in text
    client = pb.connect(pb.DIRECT)
    try:
        robot = pb.loadURDF(str(path), flags=pb.URDF_USE_INERTIA_FROM_FILE,
                            physicsClientId=client)
        masses = {}
        for i in range(pb.getNumJoints(robot, physicsClientId=client)):
            name = pb.getJointInfo(robot, i, physicsClientId=client)[12].decode()
            masses[name] = pb.getDynamicsInfo(robot, i, physicsClientId=client)[0]
    finally:
        pb.disconnect(client)
    for link in regressor.limb.links:
        i = result.names.index(f"{link}.m")
        assert masses[link] == pytest.approx(result.values[i], rel=1e-12)


def test_refuses_to_overwrite(tmp_path: Path,
                              estimate: tuple[RobotModel, LimbRegressor, StandardEstimate]
                              ) -> None:
    model, _, result = estimate
    path = _written(tmp_path, model, result)
    before = path.read_text()
    inertial, terms = urdf_values(result.names, result.values)
    with pytest.raises(OutputError, match="exists"):
        write_urdf(path, model.urdf, inertial, terms)
    assert path.read_text() == before
    write_urdf(path, model.urdf, inertial, terms, force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["identified.urdf"]


@pytest.mark.skipif(not GO2.exists(), reason="needs ../shared/external/unitree-urdfs")
@pytest.mark.parametrize("scale", [1.3, 0.2])
def test_lumped_fixed_links_add_up_to_the_identified_body(scale: float) -> None:
    """Go2: the foot is fixed to the calf and a rotor to the thigh. With the bodies 30 % heavier
    the calf link gets the remainder; at 20 % of their mass the remainder is no body, and every
    link gets its mass share. Either way pinocchio lumps the written links into the body."""
    text = GO2.read_text()
    model = RobotModel.from_urdf(text)
    limb = model.limbs[0]
    original = model.standard_parameters()
    names = [n for n in original if n.rpartition(".")[0] in limb.links]
    identified = {n: scale * original[n] for n in names}  # a consistent body scaled
    written = identified_urdf(text, identified, {limb.joints[0]: (0.5, 0.25)})
    assert bool(written.warnings) == (scale < 1)
    again = RobotModel.from_urdf(written.text).standard_parameters()
    for n in names:
        assert again[n] == pytest.approx(identified[n], rel=1e-9, abs=1e-12)
    other = [n for n in original if n not in identified
             and not n.startswith(f"{limb.joints[0]}.")]
    assert all(math.isclose(again[n], original[n], rel_tol=1e-12, abs_tol=1e-15)
               for n in other)
    assert again[f"{limb.joints[0]}.fv"] == 0.5 and again[f"{limb.joints[0]}.fc"] == 0.25
    assert "<!--" not in text or "<!--" in written.text
    assert text.count("<mesh") == written.text.count("<mesh")
