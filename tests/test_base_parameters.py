"""Tests of legid.base_parameters: Table I's structure, Theorem 1, lossless reduction.

Expected counts and coefficients come from the paper (Table I: 32 = 24 + 8, 5/9/9/9, the
coefficients l1², l2², l3² from paper16's link lengths in its URDF), from the field notes'
independent rank measurements (17 vs 21 for a 3-joint leg) and from hand-built matrices.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legid.base_parameters import (
    compute_base_parameters,
    structural_base_parameters,
    structural_excitation,
)
from legid.errors import IdentificationError
from legid.friction import FrictionModel
from legid.model import RobotModel
from legid.regressors import BaseMotion, LimbRegressor

ROOT = Path(__file__).resolve().parents[1]
EXTERNAL = Path(__file__).resolve().parents[2] / "shared" / "external"
PAPER16 = ROOT / "recorder" / "robots" / "paper16.urdf"
L1, L2, L3 = 0.08, 0.35, 0.40  # [m] paper16's HAA->HFE, HFE->KFE, KFE->AFE (its URDF origins)
# K is computed from a QR of exact regressor rows: round-off relative to O(1) coefficients.
ROUND_OFF = 1e-9


@pytest.fixture(scope="module")
def paper16_lf() -> LimbRegressor:
    if not PAPER16.exists():
        pytest.skip("recorder/robots/paper16.urdf not generated yet")
    return LimbRegressor(RobotModel.from_urdf_file(PAPER16), "LF")


def test_paper16_lf_fixed_body_has_table_i_base_parameters(paper16_lf: LimbRegressor) -> None:
    bp = structural_base_parameters(paper16_lf, moving_base=False)
    assert bp.rank == 32
    friction = [n for n in np.array(bp.standard_names)[bp.independent] if n.endswith((".fv",
                                                                                      ".fc"))]
    assert len(friction) == 8
    assert np.bincount(bp.link, minlength=5)[1:].tolist() == [5, 9, 9, 9]
    names = bp.standard_names
    K = bp.combination

    def row(leader: str) -> np.ndarray:
        j = names.index(leader)
        (i,) = np.flatnonzero(bp.independent == j)
        return K[i]

    def coef(leader: str, term: str) -> float:
        return float(row(leader)[names.index(term)])

    # δb1 = I1xx + I2zz + I3zz + I4zz + l1²(m2 + m3 + m4)
    for link in ("THIGH", "SHANK", "FOOT"):
        assert coef("LF_HIP.I_xx", f"LF_{link}.I_zz") == pytest.approx(1.0, abs=ROUND_OFF)
        assert coef("LF_HIP.I_xx", f"LF_{link}.m") == pytest.approx(L1**2, abs=ROUND_OFF)
    # δb6 = I2xx − I2zz + l2²(m3 + m4), δb7 = I2yy + l2²(m3 + m4)
    assert coef("LF_THIGH.I_xx", "LF_THIGH.I_zz") == pytest.approx(-1.0, abs=ROUND_OFF)
    for leader in ("LF_THIGH.I_xx", "LF_THIGH.I_yy"):
        for link in ("SHANK", "FOOT"):
            assert coef(leader, f"LF_{link}.m") == pytest.approx(L2**2, abs=ROUND_OFF)
    # δb15/16 = I3xx − I3zz + l3² m4, I3yy + l3² m4; link 4: I4xx − I4zz, I4yy alone.
    assert coef("LF_SHANK.I_yy", "LF_FOOT.m") == pytest.approx(L3**2, abs=ROUND_OFF)
    assert np.count_nonzero(np.abs(row("LF_FOOT.I_yy")) > ROUND_OFF) == 1
    # Link 1 turns about an axis fixed in the body: its mass never enters; the foot's mass
    # regroups onto the proximal links (it is in no base parameter of its own).
    assert "LF_HIP.m" in bp.unidentifiable and "LF_FOOT.m" not in bp.unidentifiable
    assert names.index("LF_FOOT.m") not in bp.independent
    expressions = dict(zip(bp.names, bp.expressions(), strict=True))
    fv_row = list(bp.independent).index(names.index("LF_HAA.fv"))
    assert expressions[bp.names[fv_row]] == "LF_HAA.fv"
    assert "0.1225*(LF_SHANK.m + LF_FOOT.m)" in " ".join(bp.expressions())


def test_theorem_1_joint_s_involves_only_links_at_or_after_s(paper16_lf: LimbRegressor) -> None:
    bp = structural_base_parameters(paper16_lf, moving_base=False)
    Wb = bp.reduce(structural_excitation(paper16_lf, moving_base=False, seed=11))
    for s in range(1, 5):
        proximal = bp.link < s
        assert np.abs(Wb[:, s - 1, proximal]).max(initial=0.0) == 0.0
        assert np.abs(Wb[:, s - 1, bp.link == s]).min(axis=0).max() > 0.0


def test_reduction_loses_nothing_on_fresh_data(paper16_lf: LimbRegressor) -> None:
    for moving in (False, True):
        bp = structural_base_parameters(paper16_lf, moving_base=moving, seed=1)
        W = structural_excitation(paper16_lf, moving_base=moving, seed=2, n_samples=50)
        delta = np.random.default_rng(3).normal(size=paper16_lf.n_parameters)
        np.testing.assert_allclose(W @ delta, bp.reduce(W) @ bp.values(delta), rtol=0,
                                   atol=ROUND_OFF * np.abs(W @ delta).max())


def test_body_rotation_makes_more_parameters_identifiable() -> None:
    """Field notes: a 3-joint leg (roll, pitch, knee) has 17 inertial base parameters with the
    hip fixed or only translating, 21 when the body rotates."""
    path = EXTERNAL / "unitree-urdfs" / "go1.urdf"
    if not path.exists():
        pytest.skip("shared/external absent")
    reg = LimbRegressor(RobotModel.from_urdf_file(path), "FL",
                        friction=FrictionModel(viscous=False, coulomb=False))
    assert structural_base_parameters(reg, moving_base=False).rank == 17
    assert structural_base_parameters(reg, moving_base=True).rank == 21
    rng = np.random.default_rng(4)
    n = 200
    q = rng.uniform(-3, 3, (n, 3))
    tilt_only = BaseMotion(np.zeros((n, 3)), np.zeros((n, 3)), rng.normal(0, 10, (n, 3)))
    W = reg.inverse_dynamics(q, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), tilt_only)
    assert compute_base_parameters(W, reg.parameter_names, reg.link_of_parameter).rank == 17


def test_hand_built_dependencies_and_relative_tolerance() -> None:
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(2, 40))
    W = np.column_stack([a, b, a + 2 * b, np.zeros(40), -3 * b])
    names = ("x", "y", "z", "u", "w")
    for scale in (1.0, 1e-6, 1e8):  # the tolerance is relative: the scale changes nothing
        bp = compute_base_parameters(scale * W, names, [1, 2, 2, 2, 3])
        assert bp.rank == 2
        np.testing.assert_allclose(bp.combination, [[1, 0, 1, 0, 0], [0, 1, 2, 0, -3]],
                                   atol=ROUND_OFF)
        assert bp.unidentifiable == ("u",)
        assert bp.link.tolist() == [1, 2]
        assert bp.expressions() == ("x + z", "y + 2*z - 3*w")


def test_bad_inputs_raise_identification_error() -> None:
    with pytest.raises(IdentificationError, match="names and links"):
        compute_base_parameters(np.ones((4, 3)), ("a", "b"), [1, 1])
    with pytest.raises(IdentificationError, match="zero"):
        compute_base_parameters(np.zeros((4, 2)), ("a", "b"), [1, 1])
    with pytest.raises(IdentificationError, match="NaN"):
        compute_base_parameters(np.full((4, 2), np.nan), ("a", "b"), [1, 1])
    bp = compute_base_parameters(np.eye(3), ("a", "b", "c"), [1, 2, 3])
    with pytest.raises(IdentificationError, match="columns"):
        bp.reduce(np.ones((2, 4)))
