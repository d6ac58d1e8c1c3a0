"""The accelerometer-bias shortcut: a specific-force offset changes the rows by G(q)·b.

``LimbRegressor.specific_force_rows`` (numpy forward kinematics, ``legid.uniform_force``) is
checked against pinocchio's regressor evaluated sample by sample with the shifted specific force,
on robots with rotated and offset IMUs and a prismatic joint. The analysis that adds these rows
to the measured ones is checked against the analysis that evaluates every shifted row with
pinocchio (the former path, forced here).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legid.discrete_momentum import rows as discrete_rows
from legid.discrete_momentum import specific_force_offsets
from legid.model import RobotModel
from legid.regressors import BaseMotion, LimbRegressor
from tests.robot_files import ANYMAL_C, GO1, HYQ, PYBULLET_DATA, SOLO12, robot_file

PAPER16 = Path(__file__).resolve().parents[1] / "recorder" / "robots" / "paper16.urdf"
ROBOTS = [PAPER16, HYQ, ANYMAL_C, SOLO12, GO1, PYBULLET_DATA / "cartpole.urdf"]
OFFSETS = np.array([[0.3, 0.0, 0.0], [0.0, -0.7, 0.0], [0.0, 0.0, 1.1], [0.2, 0.5, -0.4]])


def _samples(reg: LimbRegressor, n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    q, dq, ddq = rng.normal(size=(3, n, reg.n_joints))
    w, dw, f = rng.normal(size=(3, n, 3))
    f += np.array([0.0, 0.0, 9.81])
    return q, dq, ddq, w, dw, f


@pytest.mark.parametrize("path", ROBOTS, ids=lambda p: p.name)
def test_rows_change_as_pinocchio_says(path: Path) -> None:
    """H(f + b) − H(f) from pinocchio, sample by sample, equals the kinematic rows."""
    model = RobotModel.from_urdf_file(robot_file(path))
    for limb in model.limbs:
        reg = LimbRegressor(model, limb.name)
        q, dq, ddq, w, dw, f = _samples(reg, 40, 1)
        H = reg.inverse_dynamics(q, dq, ddq, BaseMotion(w, dw, f))
        change = reg.specific_force_rows(q, OFFSETS)
        assert change.shape == (len(OFFSETS), 40, reg.n_joints, reg.n_parameters)
        moved = 0.0
        for b, rows in zip(OFFSETS, change, strict=True):
            shifted = reg.inverse_dynamics(q, dq, ddq, BaseMotion(w, dw, f + b))
            moved = max(moved, np.max(np.abs(shifted - H)))
            assert np.max(np.abs(shifted - H - rows)) <= 1e-12 * np.max(np.abs(H))
        assert moved > 1e-3  # the offsets do move the rows


@pytest.mark.parametrize("path", [PAPER16, HYQ], ids=lambda p: p.name)
@pytest.mark.parametrize("trapezoid", [False, True])
def test_acceleration_free_rows_change(path: Path, trapezoid: bool) -> None:
    """The windowed integrals of the change equal the acceleration-free rows evaluated with the
    shifted specific force (both discretizations)."""
    model = RobotModel.from_urdf_file(robot_file(path))
    reg = LimbRegressor(model, model.limbs[0].name)
    n = 900
    q, dq, _, w, dw, f = _samples(reg, n, 2)
    q, dq = np.cumsum(q, axis=0) * 1e-3, np.cumsum(dq, axis=0) * 1e-2  # smooth-ish paths
    t = np.arange(n) * 1e-3
    tau = np.ones((n, reg.n_joints))
    b = OFFSETS[3]

    def evaluated(force: np.ndarray) -> list[np.ndarray]:
        base = BaseMotion(w, dw, force)
        parts = (reg.iter_acceleration_free(t, q, dq, tau, base, window_s=0.2, chunk=256)
                 if trapezoid else discrete_rows(reg, t, q, dq, tau, base, window_s=0.2,
                                                 chunk=256))
        return [K for _, K, _ in parts]

    nominal, shifted = evaluated(f), evaluated(f + b)
    changes = list(specific_force_offsets(reg, t, q, b[None], window_s=0.2, chunk=256,
                                          trapezoid=trapezoid))
    assert len(changes) == len(nominal) > 1
    scale = max(np.max(np.abs(K)) for K in nominal)
    for K0, K1, (_, dK) in zip(nominal, shifted, changes, strict=True):
        assert np.max(np.abs(K1 - K0)) > 1e-4
        assert np.max(np.abs(K1 - K0 - dK[0])) <= 1e-12 * scale
