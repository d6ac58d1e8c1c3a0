"""The numpy joint-torque regressor of a limb (``legid.limb_torque_rows``) against pinocchio.

``pin.computeJointTorqueRegressor`` of the limb's reduced free-flyer model, sample by sample,
with the base at rest in translation and random ω, ω̇, origin acceleration and joint motion, on
robots with rotated and offset IMUs, 3- and 4-joint limbs and a prismatic joint.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from legid.limb_torque_rows import LimbTorqueRows
from legid.model import RobotModel
from legid.regressors import LimbRegressor
from tests.robot_files import ANYMAL_C, GO1, HYQ, PYBULLET_DATA, SOLO12, robot_file

PAPER16 = Path(__file__).resolve().parents[1] / "recorder" / "robots" / "paper16.urdf"
ROBOTS = [PAPER16, HYQ, ANYMAL_C, SOLO12, GO1, PYBULLET_DATA / "cartpole.urdf"]


def _pinocchio_rows(reg: LimbRegressor, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
                    w: np.ndarray, dw: np.ndarray, a0: np.ndarray) -> np.ndarray:
    model = reg.reduced_model
    data = model.createData()
    ids = [model.getJointId(name) for name in reg.limb.joints]
    cols = np.concatenate([10 * (j - 1) + np.arange(10) for j in ids])
    qp = reg.configurations(q)
    out = []
    for i in range(q.shape[0]):
        v, a = np.zeros(model.nv), np.zeros(model.nv)
        v[3:6], a[0:3], a[3:6] = w[i], a0[i], dw[i]
        v[reg.velocity_indices], a[reg.velocity_indices] = dq[i], ddq[i]
        full = pin.computeJointTorqueRegressor(model, data, qp[i], v, a)
        out.append(full[reg.velocity_indices][:, cols])
    return np.stack(out)


@pytest.mark.parametrize("path", ROBOTS, ids=lambda p: p.name)
def test_rows_equal_pinocchio(path: Path) -> None:
    model = RobotModel.from_urdf_file(robot_file(path))
    rng = np.random.default_rng(3)
    for limb in model.limbs:
        reg = LimbRegressor(model, limb.name)
        rows = LimbTorqueRows.of(reg)
        assert rows is not None
        n = 30
        q, dq, ddq = rng.normal(size=(3, n, reg.n_joints))
        w, dw, a0 = rng.normal(size=(3, n, 3))
        expected = _pinocchio_rows(reg, q, dq, ddq, w, dw, a0)
        got = rows.inertial(q, dq, ddq, w, dw, a0)
        assert got.shape == expected.shape
        assert np.max(np.abs(got - expected)) <= 1e-12 * np.max(np.abs(expected))


@pytest.mark.parametrize("path", [PAPER16, ANYMAL_C, PYBULLET_DATA / "cartpole.urdf"],
                         ids=lambda p: p.name)
def test_selected_columns_are_the_full_rows_columns(path: Path) -> None:
    # The base rows are evaluated in their columns alone (``columns``): the same numbers as
    # the full standard rows' columns, friction columns included, for several base motions;
    # and the rows' change per unit specific force (``specific_force_rows``) likewise.
    from legid.friction import FrictionModel
    from legid.regressors import BaseMotion

    model = RobotModel.from_urdf_file(robot_file(path))
    rng = np.random.default_rng(7)
    for limb in model.limbs:
        reg = LimbRegressor(model, limb.name, friction=FrictionModel(offset=True, armature=True))
        n = 40
        q, dq, ddq = rng.normal(size=(3, n, reg.n_joints))
        bases = [BaseMotion(*rng.normal(size=(3, n, 3))) for _ in range(2)]
        columns = np.sort(rng.choice(reg.n_parameters, size=reg.n_parameters // 2,
                                     replace=False))
        full = reg.inverse_dynamics_many(q, dq, ddq, bases)
        selected = reg.inverse_dynamics_many(q, dq, ddq, bases, columns)
        for f, s in zip(full, selected, strict=True):
            assert np.array_equal(s, f[..., columns])
        offsets = rng.normal(size=(3, 3))  # the specific-force columns too
        assert np.array_equal(reg.specific_force_rows(q, offsets, columns),
                              reg.specific_force_rows(q, offsets)[..., columns])
