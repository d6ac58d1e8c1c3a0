"""Tests of legid.contact_forces and the foot kinematics of legid.regressors.

References: central finite differences of the foot position (Jacobian), an exactly known force
mapped through Jᵀ (the solve), the simulator's ground-truth contact forces of a short trot
estimated with the recording's *true* parameters (the estimator's own error, no identification),
and a JSON document written here by hand (the loader).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from legid import AnalysisOptions, analyze
from legid.analysis import Analysis
from legid.contact_forces import estimate_contact_forces, lowpass, solve_foot_force
from legid.errors import OptionError
from legid.model import RobotModel
from legid.parameter_files import LimbParameters, load_parameters
from legid.regressors import LimbRegressor
from legid.schema import STANDARD_GRAVITY

ROOT = Path(__file__).resolve().parents[1]
PAPER16 = ROOT / "recorder" / "robots" / "paper16.urdf"
# Central differences with step 1e-6 rad on O(1) m lever arms: truncation ~h², round-off
# ~eps/h ≈ 2e-10 m/rad.
FINITE_DIFFERENCE = 1e-8
ROUND_OFF = 1e-9
WEIGHT_SHARE = 136.68 * STANDARD_GRAVITY / 4  # [N] one foot's share of paper16's weight
# With the true parameters the estimate differs from the truth only by the differentiation
# filter (savgol on q, τ, IMU; the truth is unfiltered) and the 1 kHz contact transients left
# after the 10 Hz low-pass: measured 0.1–2 N RMS vertical per 0.25 s on this 3 s ideal trot. 3 %
# of a foot's weight share (10 N) bounds it; a wrong sign, frame or Jacobian gives hundreds of N.
TRUE_PARAMETER_TOLERANCE = 0.03 * WEIGHT_SHARE


def test_foot_jacobian_matches_finite_differences() -> None:
    model = RobotModel.from_urdf_file(PAPER16)
    regressor = LimbRegressor(model, "RH")
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.5, 0.5, size=(5, 4))
    point = np.array([0.01, -0.02, -0.45])
    _, jac = regressor.foot_kinematics(q, point)
    h = 1e-6
    for k in range(4):
        e = np.zeros(4)
        e[k] = h
        plus, _ = regressor.foot_kinematics(q + e, point)
        minus, _ = regressor.foot_kinematics(q - e, point)
        np.testing.assert_allclose(jac[:, :, k], (plus - minus) / (2 * h),
                                   atol=FINITE_DIFFERENCE)


def test_base_frame_offset_gives_the_material_point_jacobian() -> None:
    # The contact point of a rolling sphere is R·c − r·up: its Jacobian must be that of the foot's
    # material point there, i.e. of the foot-fixed point c − r·Rᵀup, evaluated at this q.
    model = RobotModel.from_urdf_file(PAPER16)
    regressor = LimbRegressor(model, "LF")
    q = np.array([[0.1, 0.4, -1.0, 0.6]])
    # The foot's rotation about y is the sum of the three pitch angles; HAA rolls about x.
    a, b = 0.1, 0.4 - 1.0 + 0.6
    roll = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    pitch = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rotation = roll @ pitch
    offset = np.array([0.0, 0.0, -0.03])
    p1, j1 = regressor.foot_kinematics(q, [0.0, 0.0, -0.45], offset_in_base=offset)
    p2, j2 = regressor.foot_kinematics(q, np.array([0.0, 0.0, -0.45]) + rotation.T @ offset)
    np.testing.assert_allclose(p1, p2, atol=ROUND_OFF)
    np.testing.assert_allclose(j1, j2, atol=ROUND_OFF)


def test_foot_position_at_zero_pose_is_the_leg_length() -> None:
    model = RobotModel.from_urdf_file(PAPER16)
    regressor = LimbRegressor(model, "LF")
    sphere = model.foot_sphere("LF")
    assert sphere.radius == pytest.approx(0.03)
    p, _ = regressor.foot_kinematics(np.zeros((1, 4)), sphere.center,
                                     offset_in_base=(0.0, 0.0, -sphere.radius))
    # Hip at (0.4, 0.16, 0), links 0.08 + 0.35 + 0.4, sphere centre 0.45 lower, radius 0.03.
    np.testing.assert_allclose(p[0], [0.4, 0.16, -1.31], atol=ROUND_OFF)


def test_solve_foot_force_inverts_the_transpose_jacobian() -> None:
    rng = np.random.default_rng(0)
    jac = rng.normal(size=(6, 3, 4))
    force = rng.normal(scale=300.0, size=(6, 3))
    residual = np.einsum("nij,ni->nj", jac, force)  # Jᵀ F
    np.testing.assert_allclose(solve_foot_force(jac, residual), force, atol=ROUND_OFF * 300)


def test_lowpass_keeps_slow_and_removes_fast_signals() -> None:
    t = np.arange(4000) / 1000.0
    slow, fast = np.sin(2 * np.pi * 1.0 * t), np.sin(2 * np.pi * 100.0 * t)
    out = lowpass(np.stack([slow + fast], axis=1), 1000.0, 10.0)[:, 0]
    inner = slice(500, 3500)
    # Butterworth order 2 twice (zero phase): gain at 1 Hz 1 − 1e-8, at 100 Hz 1e-4.
    assert np.abs(out[inner] - slow[inner]).max() < 2e-3


@pytest.fixture(scope="module")
def trot_analysis(ideal_trot: Path) -> Analysis:
    return analyze(ideal_trot, AnalysisOptions(methods=("eb",), min_speed=0.0, holdout=0.0))


def _true_parameters(analysis: Analysis) -> dict[str, LimbParameters]:
    assert analysis.inputs.recording.truth is not None
    out = {}
    for name, limb in analysis.limbs.items():
        regressor = LimbRegressor(analysis.model, name, friction=limb.dynamics.regressor.friction)
        values = limb.base.values(regressor.true_parameters(analysis.inputs.recording.truth))
        out[name] = LimbParameters(
            names=limb.base.names, values=values,
            leading=tuple(limb.base.standard_names[i] for i in limb.base.independent),
        )
    return out


def test_true_parameters_reproduce_the_true_contact_forces(trot_analysis: Analysis) -> None:
    forces = estimate_contact_forces(trot_analysis, _true_parameters(trot_analysis))
    assert set(forces) == {"LF_FOOT", "LH_FOOT", "RF_FOOT", "RH_FOOT"}
    for foot in forces.values():
        errors = foot.errors()
        assert errors["truth_rms"] is not None and errors["truth_rms"] > 0.5 * WEIGHT_SHARE
        assert errors["rms_error_vertical"] is not None
        assert errors["rms_error_vertical"] < TRUE_PARAMETER_TOLERANCE
        assert foot.errors("stance")["rms_error_3d"] is not None
        assert 0.4 < foot.stance.mean() < 0.95


def test_without_imu_the_estimate_is_worse(trot_analysis: Analysis) -> None:
    fixed = analyze(trot_analysis.source,
                    AnalysisOptions(methods=("eb",), min_speed=0.0, holdout=0.0, use_imu=False))
    params = _true_parameters(trot_analysis)
    with_imu = estimate_contact_forces(trot_analysis, params)
    without = estimate_contact_forces(fixed, params)
    for foot, estimate in with_imu.items():
        a = estimate.errors()["rms_error_vertical"]
        b = without[foot].errors()["rms_error_vertical"]
        assert a is not None and b is not None and b > a


def test_load_parameters_reads_the_json_contract(tmp_path: Path) -> None:
    document = {"limbs": {"LF": {
        "base_parameters": [
            {"name": "b01", "expression": "LF_HIP.I_xx + 0.0064*(LF_THIGH.m + LF_SHANK.m)",
             "leading": "LF_HIP.I_xx"},
            {"name": "b02", "expression": "LF_THIGH.mc_x", "leading": "LF_THIGH.mc_x"},
        ],
        "methods": {"eb": {"estimates": [0.5, None]}},
    }}}
    path = tmp_path / "hang.json"
    path.write_text(json.dumps(document))
    limb = load_parameters(path)["LF"]
    assert limb.names == ("b01", "b02")
    assert limb.leading == ("LF_HIP.I_xx", "LF_THIGH.mc_x")
    names = ("LF_HIP.m", "LF_HIP.I_xx", "LF_THIGH.m", "LF_THIGH.mc_x", "LF_SHANK.m")
    np.testing.assert_array_equal(limb.standard_vector(names), [0.0, 0.5, 0.0, 0.0, 0.0])
    with pytest.raises(OptionError, match="no method"):
        load_parameters(path, method="direct")
    # Identity comes from the structured "leading" field, never from the expression text.
    del document["limbs"]["LF"]["base_parameters"][1]["leading"]  # type: ignore[index]
    path.write_text(json.dumps(document))
    with pytest.raises(OptionError, match="leading"):
        load_parameters(path)
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(OptionError, match="not a JSON document"):
        load_parameters(tmp_path / "bad.json")
    (tmp_path / "binary.json").write_bytes(bytes(range(256)))
    with pytest.raises(OptionError, match="not a JSON document"):
        load_parameters(tmp_path / "binary.json")
    with pytest.raises(OptionError, match="cannot be read"):
        load_parameters(tmp_path / "missing.json")
