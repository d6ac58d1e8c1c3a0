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


@pytest.mark.parametrize("robot", ["paper16", "go1"])
def test_spans_evaluated_together_give_each_spans_terms(robot: str) -> None:
    # ``batched_step_terms`` evaluates the window groups of several runs of moving samples in
    # one call: each group's terms and specific-force changes are those of ``step_terms`` and
    # ``specific_force_offsets`` on its own span, number for number.
    from legid.discrete_momentum import batched_step_terms, specific_force_offsets, step_terms
    from tests.robot_files import GO1, robot_file

    if robot == "paper16":
        model = RobotModel.from_urdf(simulate(ScenarioConfig(duration_s=0.05)).urdf,
                                     imu_link="imu")
    else:
        model = RobotModel.from_urdf_file(robot_file(GO1))
    limb = model.limbs[0].name
    regressor = LimbRegressor(model, limb)
    rng = np.random.default_rng(8)
    n, offsets = regressor.n_joints, np.eye(3)
    spans = []
    for length in (37, 900, 5000, 260, 3):  # runs of moving samples, short and long
        t = np.cumsum(rng.uniform(0.9e-3, 1.1e-3, size=length))
        q, dq, tau = rng.normal(size=(3, length, n))
        bases = [BaseMotion(*rng.normal(size=(3, length, 3))) for _ in range(2)]
        spans.append((t, q, dq, tau, bases))
    columns = np.arange(0, regressor.n_parameters, 2)
    got = list(batched_step_terms(regressor, spans, window_s=0.25, chunk=4096,
                                  columns=columns, offsets=offsets, force_columns=columns))
    expected = []
    for i, (t, q, dq, tau, bases) in enumerate(spans):
        changes = specific_force_offsets(regressor, t, q, offsets, window_s=0.25, chunk=4096,
                                         trapezoid=False, columns=columns)
        for (k, bounds, terms, torques), (_, dK) in zip(
                step_terms(regressor, t, q, dq, tau, bases, window_s=0.25, chunk=4096,
                           columns=columns), changes, strict=True):
            expected.append((i, k, bounds, terms, torques, dK))
    assert len(got) == len(expected) > len(spans)
    for g, e in zip(got, expected, strict=True):
        assert g[:2] == e[:2] and np.array_equal(g[2], e[2])
        for a, b in zip(g[3], e[3], strict=True):
            assert np.array_equal(a, b)
        assert np.array_equal(g[4], e[4]) and np.array_equal(g[5], e[5])
