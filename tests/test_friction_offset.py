"""The friction offset chosen from the data (``legid.friction_offset``).

Torques are the paper16 leg's hung-from-a-fixed-body dynamics (the regressor times the URDF's
parameters: ``test_regressors.py`` holds that product to pinocchio's whole-body RNEA) plus
viscous and Coulomb friction, the realistic profile's torque noise (0.05 N·m white) and, where
said, a sensor offset.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legid.friction import FrictionModel
from legid.friction_offset import _RCOND, OFFSET_SHARE, chosen_friction, offset_test
from legid.model import RobotModel
from legid.regressors import BaseMotion, LimbRegressor
from legid.sampling import StructureValues
from legid.schema import STANDARD_GRAVITY
from tests.robot_files import GO1, HYQ, robot_file

PAPER16 = Path(__file__).resolve().parents[1] / "recorder" / "robots" / "paper16.urdf"
TORQUE_NOISE = 0.05  # N·m, the realistic profile's torque sensor
OFFSET = 0.3  # N·m on one joint, a few times the noise (the Panda's are 0.1-0.3 N·m)


def _sample(offset_joint: int | None, noise: float, seed: int = 3, tilt: float = 0.0,
            robot: Path = PAPER16, limb: str = "LF") -> tuple[LimbRegressor, StructureValues]:
    if not robot.exists():
        pytest.skip(f"{robot} not available")
    model = RobotModel.from_urdf_file(robot_file(robot))
    regressor = LimbRegressor(model, limb, friction=FrictionModel())
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 20.0, 0.005)
    n = regressor.n_joints
    freq = rng.uniform(0.2, 0.8, size=(3, n))
    amp = rng.uniform(0.2, 0.5, size=(3, n))
    phase = rng.uniform(0, 2 * np.pi, size=(3, n))
    arg = 2 * np.pi * freq[None] * t[:, None, None] + phase[None]
    q = np.sum(amp * np.sin(arg), axis=1)
    dq = np.sum(amp * 2 * np.pi * freq * np.cos(arg), axis=1)
    ddq = np.sum(-amp * (2 * np.pi * freq) ** 2 * np.sin(arg), axis=1)
    up = np.array([0, 0, STANDARD_GRAVITY])
    motion = BaseMotion.fixed(t.shape[0], specific_force=up)
    truth = dict(model.standard_parameters())
    truth.update({f"{j}.{k}": 1.0 for j in regressor.limb.joints for k in ("fv", "fc")})
    # The torques of a body tilted by ``tilt`` [rad] about x (an accelerometer bias, a base out
    # of level), analyzed as upright.
    real = BaseMotion.fixed(t.shape[0], specific_force=STANDARD_GRAVITY * np.array(
        [0.0, np.sin(tilt), np.cos(tilt)]))
    tau = regressor.inverse_dynamics(q, dq, ddq, real) @ regressor.true_parameters(truth)
    tau = tau + rng.normal(0.0, noise, size=tau.shape)
    if offset_joint is not None:
        tau[:, offset_joint] += OFFSET
    used = np.abs(dq) > 0.05
    return regressor, StructureValues(q, dq, ddq, motion, tau, used)


def test_a_torque_sensor_offset_is_found_and_measured() -> None:
    regressor, values = _sample(offset_joint=2, noise=TORQUE_NOISE)
    test = offset_test(regressor, values, body_rotates=False)
    assert test.included
    assert test.share[2] >= OFFSET_SHARE
    assert test.offset[2] == pytest.approx(OFFSET, abs=0.05)
    model = chosen_friction(regressor.friction, test)
    assert model.terms == ("fv", "fc", "fo") and not model.choose_offset
    assert "added on limb LF" in test.describe("LF")
    assert test.to_dict()["included"] is True


@pytest.mark.parametrize("noise", [0.0, TORQUE_NOISE])
def test_no_offset_is_added_to_a_log_without_one(noise: float) -> None:
    regressor, values = _sample(offset_joint=None, noise=noise)
    test = offset_test(regressor, values, body_rotates=False)
    assert not test.included
    if noise > 0:
        assert np.all(test.share < OFFSET_SHARE)
    else:  # exact torques: a round-off residual, any share of it, but no offset to speak of
        assert np.all(np.abs(test.offset) < 1e-9 * test.torque_rms)
    assert chosen_friction(FrictionModel.default(), test) == FrictionModel()


def test_a_tilted_gravity_is_not_taken_for_an_offset() -> None:
    # 0.05 rad: the realistic-uncalibrated IMU's bias is of that order (0.4 m/s² of 9.8)
    regressor, values = _sample(offset_joint=None, noise=TORQUE_NOISE, tilt=0.05)
    test = offset_test(regressor, values, body_rotates=False)
    assert not test.included
    assert np.all(test.share < OFFSET_SHARE)


def test_the_default_leaves_the_offset_to_the_data_and_terms_fix_it() -> None:
    assert FrictionModel.default().choose_offset
    assert FrictionModel.default().terms == ("fv", "fc")
    assert not FrictionModel.parse("fv,fc").choose_offset
    assert FrictionModel.default().with_offset().terms == ("fv", "fc", "fo")


def _former_fit(W: np.ndarray, tau: np.ndarray, used: np.ndarray) -> np.ndarray:
    """The test's fits as first written: the stacked, masked, weighted rows to lstsq."""
    rows = np.maximum(used.sum(axis=0), 1)
    weights, x = np.ones(tau.shape[1]), np.zeros(W.shape[-1])
    for _ in range(2):
        mask = used * weights[None, :]
        A = (W * mask[:, :, None]).reshape(-1, W.shape[-1])
        x = np.linalg.lstsq(A, (tau * mask).reshape(-1), rcond=_RCOND)[0]
        sigma = np.sqrt(_former_rss(W, tau, used, x) / rows)
        weights = 1.0 / np.maximum(sigma, 1e-12 * np.max(sigma))
    return x


def _former_rss(W: np.ndarray, tau: np.ndarray, used: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.sum(np.where(used, tau - W @ x, 0.0) ** 2, axis=0)


def _former_test(regressor: LimbRegressor, values: StructureValues) -> tuple[np.ndarray, ...]:
    """(share, offset) of the offset test computed on the rows themselves (no factors)."""
    with_fo = LimbRegressor(regressor.model, regressor.limb.name,
                            friction=regressor.friction.with_offset())
    W = with_fo.inverse_dynamics(values.q, values.dq, values.ddq, values.motion)
    names = with_fo.parameter_names
    fo = [names.index(f"{joint}.fo") for joint in with_fo.limb.joints]
    others = [c for c in range(len(names)) if c not in fo]
    first = np.zeros(len(names))
    first[others] = _former_fit(W[:, :, others], values.tau, values.used)
    tilt = with_fo.specific_force_rows(values.q, np.eye(3)) @ first
    W = np.concatenate([W, np.moveaxis(tilt, 0, -1)], axis=-1)
    keep = [*others, *range(len(names), len(names) + 3)]
    x1 = _former_fit(W, values.tau, values.used)
    x0 = np.zeros(W.shape[-1])
    x0[keep] = _former_fit(W[:, :, keep], values.tau, values.used)
    rss1 = _former_rss(W, values.tau, values.used, x1)
    rss0 = _former_rss(W, values.tau, values.used, x0)
    return (rss0 - rss1) / rss0, x1[fo]


@pytest.mark.parametrize(("robot", "limb", "offset_joint"),
                         [(PAPER16, "LF", 2), (PAPER16, "RH", None), (GO1, "FL", 1),
                          (HYQ, "rh", None)], ids=["paper16-LF", "paper16-RH", "go1", "hyq"])
def test_the_factored_fits_equal_the_fits_on_the_rows(robot: Path, limb: str,
                                                      offset_joint: int | None) -> None:
    # Each joint's rows are reduced to their triangular factor before the fits: the same
    # shares and offsets as the least squares on the stacked rows, to round-off.
    regressor, values = _sample(offset_joint=offset_joint, noise=TORQUE_NOISE, robot=robot,
                                limb=limb)
    test = offset_test(regressor, values, body_rotates=False)
    share, offset = _former_test(regressor, values)
    assert np.max(np.abs(test.share - share)) <= 1e-9
    assert np.max(np.abs(test.offset - offset)) <= 1e-9 * np.max(test.torque_rms)
