"""The discrete momentum form closes exactly on PyBullet's semi-implicit Euler recordings.

Truth: the simulator's own arrays (joint positions, backward-difference velocities, exact IMU)
and its true parameters; no signal processing involved.
"""

from __future__ import annotations

import numpy as np
import pytest

from legid.model import RobotModel
from legid.regressors import BaseMotion, LimbRegressor
from recorder.scenarios import ScenarioConfig, simulate


@pytest.mark.parametrize("scenario", ["hang", "shake"])
def test_discrete_momentum_rows_close_to_round_off(scenario: str) -> None:
    result = simulate(ScenarioConfig(scenario=scenario, duration_s=1.0, seed=2))
    model = RobotModel.from_urdf(result.urdf, imu_link="imu")
    regressor = LimbRegressor(model, "LF")
    cols = [result.joints.names.index(j) for j in model.limb("LF").joints]
    n = result.q.shape[0]
    t_s = np.arange(n) * 1e-3
    base = BaseMotion(result.omega, result.omega_dot, result.specific_force)
    delta = regressor.true_parameters(result.parameters)
    worst = 0.0
    scale = 0.0
    for _, K, Y in regressor.iter_discrete_momentum(
        t_s, result.q[:, cols], result.dq[:, cols], result.tau[:, cols], base, window_s=0.25
    ):
        worst = max(worst, float(np.max(np.abs(K @ delta - Y))))
        scale = max(scale, float(np.max(np.abs(Y))))
    # Round-off of ~250-term sums of N·m·ms terms; the trapezoid momentum form misses by ~1e-3.
    assert worst <= 1e-9 * max(scale, 1.0)


def test_discrete_momentum_equals_summed_inverse_dynamics_rows() -> None:
    result = simulate(ScenarioConfig(duration_s=0.3, seed=4))
    model = RobotModel.from_urdf(result.urdf, imu_link="imu")
    regressor = LimbRegressor(model, "RH")
    cols = [result.joints.names.index(j) for j in model.limb("RH").joints]
    q, dq = result.q[:, cols], result.dq[:, cols]
    base = BaseMotion(result.omega, result.omega_dot, result.specific_force)
    t_s = np.arange(q.shape[0]) * 1e-3
    (_, K, _), = list(
        regressor.iter_discrete_momentum(t_s, q, dq, result.tau[:, cols], base, window_s=10.0)
    )
    # Independent path: the inverse-dynamics rows at forward-difference accelerations, summed.
    ddq = np.diff(dq, axis=0) / 1e-3
    W = regressor.inverse_dynamics(q[:-1], dq[:-1], ddq, base.take(slice(0, q.shape[0] - 1)))
    np.testing.assert_allclose(K, 1e-3 * np.cumsum(W, axis=0), rtol=1e-12, atol=1e-12)
