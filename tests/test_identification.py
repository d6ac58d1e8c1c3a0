"""Tests of legid.identification against physics.

The reference is a 4-joint x-y-y-y leg hung from a fixed body (the paper's limb, Table I),
built with pinocchio from a URDF written here. Torques come from pinocchio's RNEA plus the
friction law f_v q̇ + f_c sgn q̇ (Eq. 22), never from the code under test; the base parameters
δ_b = δ_i + β δ_d come from a small QR reduction written here (independent of
legid.base_parameters), which reproduces the 32 base parameters of Table I.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest
from scipy.signal import savgol_filter

from legid.errors import IdentificationError
from legid.identification import (
    LimbAccumulator,
    MethodResult,
    predict,
    solve_direct,
    solve_eb,
    solve_link_of,
)

# Exact data: the solves are backward stable; round-off (1e-16) amplified by the condition number
# of the column-scaled problems (~1e3-1e4 here) and by the reduction's own β stays far below this.
EXACT_RTOL = 1e-8
# Calibration: |error| <= 3 standard errors holds for 99.7% of Gaussian estimates; the brief asks
# for at least 95%, which leaves room for the jackknife's own sampling noise (~30 batches).
COVERAGE_K = 3.0
COVERAGE_MIN = 0.95

DT = 1e-3  # [s], 1 kHz
DURATION = 8.0  # [s]

URDF = """<?xml version="1.0"?>
<robot name="leg4">
  <link name="body">
    <inertial><origin xyz="0 0 0"/><mass value="20"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="body"/><child link="l1"/><origin xyz="0.3 0.2 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="1000" velocity="100"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="0.02 0.05 -0.01" rpy="0.1 0.2 0.3"/><mass value="3.0"/>
      <inertia ixx="0.02" ixy="0.001" ixz="0.002" iyy="0.03" iyz="0.001" izz="0.025"/></inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/><origin xyz="0 0.1 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="1000" velocity="100"/>
  </joint>
  <link name="l2">
    <inertial><origin xyz="0.01 0.02 -0.15" rpy="-0.2 0.1 0.4"/><mass value="2.5"/>
      <inertia ixx="0.05" ixy="0.002" ixz="-0.003" iyy="0.06" iyz="0.002" izz="0.01"/></inertial>
  </link>
  <joint name="j3" type="revolute">
    <parent link="l2"/><child link="l3"/><origin xyz="0 0 -0.35" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="1000" velocity="100"/>
  </joint>
  <link name="l3">
    <inertial><origin xyz="-0.01 0.015 -0.17" rpy="0.3 -0.1 0.2"/><mass value="2.0"/>
      <inertia ixx="0.04" ixy="-0.001" ixz="0.002" iyy="0.045" iyz="0.001" izz="0.008"/></inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="l3"/><child link="l4"/><origin xyz="0 0 -0.35" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="1000" velocity="100"/>
  </joint>
  <link name="l4">
    <inertial><origin xyz="0.02 -0.01 -0.05" rpy="0.2 0.3 -0.1"/><mass value="0.5"/>
      <inertia ixx="0.002" ixy="0.0001" ixz="0.0002" iyy="0.0025" iyz="0.0001" izz="0.001"/>
    </inertial>
  </link>
</robot>
"""
FV = np.array([1.2, 0.9, 0.7, 0.3])  # viscous friction [N·m·s/rad]
FC = np.array([1.0, 0.8, 0.6, 0.2])  # Coulomb friction [N·m]
N_JOINTS = 4


@dataclass(frozen=True)
class Leg:
    """Regressor rows and torques of one trajectory, and the reference base parameters."""

    W_full: np.ndarray  # (N, n, p) standard-parameter regressor (inertial + friction)
    tau: np.ndarray  # (N, n) RNEA + friction torques [N·m]
    W_b: np.ndarray  # (N, n, n_b)
    delta_b: np.ndarray  # (n_b,) true base parameters
    names: tuple[str, ...]
    link: np.ndarray  # (n_b,) Definition 1


def _trajectory(rng: np.random.Generator, *, lock_last: bool = False) -> tuple[np.ndarray, ...]:
    """Multisine joint motion q, q̇, q̈ (N, 4) sampled at 1 kHz."""
    t = np.arange(0.0, DURATION, DT)[:, None]
    q = np.zeros((t.shape[0], N_JOINTS))
    v = np.zeros_like(q)
    a = np.zeros_like(q)
    for j in range(N_JOINTS):
        for _ in range(3):
            amp, f, phase = rng.uniform(0.2, 0.5), rng.uniform(0.2, 1.5), rng.uniform(0, 2 * np.pi)
            w = 2 * np.pi * f
            q[:, j] += amp * np.sin(w * t[:, 0] + phase)
            v[:, j] += amp * w * np.cos(w * t[:, 0] + phase)
            a[:, j] += -amp * w**2 * np.sin(w * t[:, 0] + phase)
    if lock_last:
        q[:, 3], v[:, 3], a[:, 3] = 0.4, 0.0, 0.0
    return q, v, a


def _rows(model: pin.Model, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, ...]:
    """Standard regressor (N, n, 48), columns per link [10 inertial, fv, fc], and torques."""
    data = model.createData()
    N = q.shape[0]
    W = np.zeros((N, N_JOINTS, 12 * N_JOINTS))
    tau = np.zeros((N, N_JOINTS))
    for i in range(N):
        Y = pin.computeJointTorqueRegressor(model, data, q[i], v[i], a[i])
        tau[i] = pin.rnea(model, data, q[i], v[i], a[i]) + FV * v[i] + FC * np.sign(v[i])
        for k in range(N_JOINTS):
            W[i, :, 12 * k : 12 * k + 10] = Y[:, 10 * k : 10 * k + 10]
            W[i, k, 12 * k + 10] = v[i, k]
            W[i, k, 12 * k + 11] = np.sign(v[i, k])
    return W, tau


def _standard_parameters(model: pin.Model) -> np.ndarray:
    return np.concatenate(
        [
            np.concatenate([model.inertias[k + 1].toDynamicParameters(), [FV[k], FC[k]]])
            for k in range(N_JOINTS)
        ]
    )


def _reduce(W: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, ...]:
    """Proximal-first QR reduction: independent columns, δ_b = δ_i + β δ_d, Definition 1 links."""
    stack = W.reshape(-1, W.shape[-1])
    norms = np.linalg.norm(stack, axis=0)
    r = np.linalg.qr(stack / np.where(norms > 0, norms, 1.0), mode="r")
    diag = np.abs(np.diag(r))
    independent = np.flatnonzero(diag > 1e-8 * diag.max())
    dependent = np.setdiff1d(np.arange(stack.shape[1]), independent)
    beta = np.linalg.lstsq(stack[:, independent], stack[:, dependent], rcond=None)[0]
    delta_b = delta[independent] + beta @ delta[dependent]
    link_of = np.arange(stack.shape[1]) // 12 + 1
    # β on unit-norm columns: round-off is ~1e-12, true couplings are O(l²) ~ 1e-2..1.
    safe = np.where(norms > 0, norms, 1.0)
    significant = np.abs(beta * safe[independent][:, None] / safe[dependent]) > 1e-8
    link = link_of[independent].copy()
    for b, row in enumerate(significant):  # Definition 1: smallest link among the terms
        link[b] = min(link[b], *link_of[dependent[row]], link[b])
    return independent, delta_b, link


@pytest.fixture(scope="module")
def model() -> pin.Model:
    return pin.buildModelFromXML(URDF)


@pytest.fixture(scope="module")
def leg(model: pin.Model) -> Leg:
    q, v, a = _trajectory(np.random.default_rng(0))
    W, tau = _rows(model, q, v, a)
    independent, delta_b, link = _reduce(W, _standard_parameters(model))
    names = tuple(f"b{i + 1:02d}" for i in range(independent.size))
    return Leg(W, tau, W[:, :, independent], delta_b, names, link)


def _accumulate(W_b: np.ndarray, Y: np.ndarray, chunks: list[int] | None = None) -> LimbAccumulator:
    acc = LimbAccumulator(W_b.shape[1], W_b.shape[2])
    bounds = [0, *np.cumsum(chunks or [W_b.shape[0]]).tolist()]
    for lo, hi in itertools.pairwise(bounds):
        acc.add(W_b[lo:hi], Y[lo:hi])
    return acc


def _relative_error(estimate: np.ndarray, truth: np.ndarray) -> float:
    return float(np.max(np.abs(estimate - truth)) / np.max(np.abs(truth)))


def test_reference_leg_has_the_32_base_parameters_of_table_one(leg: Leg) -> None:
    # Table I: 24 inertial + 8 friction base parameters, 6 + 8 + 9 + 9 per link incl. friction.
    assert leg.delta_b.size == 32
    assert np.bincount(leg.link, minlength=5)[1:].tolist() == [5, 9, 9, 9]
    # The reduction loses nothing: W δ = W_b δ_b = RNEA + friction.
    np.testing.assert_allclose(predict(leg.W_b, leg.delta_b), leg.tau, rtol=0, atol=1e-9)


def test_exact_data_recovers_base_parameters(leg: Leg) -> None:
    acc = _accumulate(leg.W_b, leg.tau)
    direct = solve_direct(acc, leg.names)
    eb = solve_eb(acc, leg.names, leg.link)
    for result in (direct, eb):
        assert result.identifiable.all()
        assert _relative_error(result.estimates, leg.delta_b) < EXACT_RTOL
        assert np.all(result.residual_rms < 1e-9 * np.sqrt(np.mean(leg.tau**2)))
    assert not [w for w in eb.warnings if "deferred" in w or "Theorem" in w]
    assert len(direct.condition_numbers) == 1 and len(eb.condition_numbers) == N_JOINTS


def test_theorem_1_holds_on_the_data(leg: Leg) -> None:
    norms = LimbAccumulator(N_JOINTS, leg.delta_b.size)
    norms.add(leg.W_b, leg.tau)
    column_norms = norms.column_norms()
    direct_norms = np.linalg.norm(leg.W_b, axis=0)  # (n, n_b) from the rows themselves
    np.testing.assert_allclose(column_norms, direct_norms, rtol=1e-10, atol=1e-12)
    for s in range(1, N_JOINTS + 1):
        row = direct_norms[s - 1]
        assert np.all(row[leg.link < s] == 0.0), "Theorem 1: no proximal parameter in row s"
        assert np.all(row[leg.link == s] > 0.0), "Theorem 2: all link-s parameters in row s"
    np.testing.assert_array_equal(solve_link_of(column_norms), leg.link)
    eb = solve_eb(_accumulate(leg.W_b, leg.tau), leg.names, leg.link)
    for s in range(1, N_JOINTS + 1):
        expected = {leg.names[j] for j in np.flatnonzero(leg.link == s)}
        assert set(eb.steps[s - 1]) == expected


def test_condition_numbers_are_those_of_the_rows(leg: Leg) -> None:
    acc = _accumulate(leg.W_b, leg.tau)
    direct = solve_direct(acc, leg.names)
    eb = solve_eb(acc, leg.names, leg.link)
    stacked = leg.W_b.reshape(-1, leg.delta_b.size)
    assert direct.condition_numbers[0] == pytest.approx(np.linalg.cond(stacked), rel=1e-8)
    for s in range(1, N_JOINTS + 1):
        step_rows = leg.W_b[:, s - 1][:, leg.link == s]
        assert eb.condition_numbers[s - 1] == pytest.approx(np.linalg.cond(step_rows), rel=1e-8)


def test_streaming_in_chunks_equals_one_chunk(leg: Leg) -> None:
    rng = np.random.default_rng(1)
    chunks = rng.integers(1, 700, size=60).tolist()
    chunks.append(leg.W_b.shape[0] - sum(chunks))
    one = _accumulate(leg.W_b, leg.tau)
    many = _accumulate(leg.W_b, leg.tau, chunks)
    assert many.n_samples == one.n_samples == leg.W_b.shape[0]
    assert many.block_rows == one.block_rows
    # Data with noise, so that the standard errors are not round-off.
    noisy = leg.tau + 0.05 * rng.standard_normal(leg.tau.shape)
    one, many = _accumulate(leg.W_b, noisy), _accumulate(leg.W_b, noisy, chunks)
    for solve in (
        lambda acc: solve_direct(acc, leg.names),
        lambda acc: solve_eb(acc, leg.names, leg.link),
    ):
        a, b = solve(one), solve(many)
        np.testing.assert_allclose(b.estimates, a.estimates, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(b.std_errors, a.std_errors, rtol=1e-7)
        np.testing.assert_allclose(b.residual_rms, a.residual_rms, rtol=1e-9)


def _coverage(results: list[MethodResult], truth: np.ndarray, iid: bool) -> float:
    inside = [
        np.abs(r.estimates - truth) <= COVERAGE_K * (r.iid_std_errors if iid else r.std_errors)
        for r in results
    ]
    return float(np.mean(inside))


def test_standard_errors_are_calibrated_under_filtered_noise(leg: Leg) -> None:
    # Torque noise low-passed by a Savitzky-Golay filter (window 51 at 1 kHz) plus a component
    # common to all joints: autocorrelated and cross-correlated residuals, as after filtering.
    direct, eb = [], []
    for seed in range(12):
        rng = np.random.default_rng(100 + seed)
        common = rng.standard_normal((leg.tau.shape[0], 1))
        white = rng.standard_normal(leg.tau.shape) + 0.5 * common
        noise = 0.5 * savgol_filter(white, 51, 3, axis=0)
        acc = _accumulate(leg.W_b, leg.tau + noise)
        direct.append(solve_direct(acc, leg.names))
        eb.append(solve_eb(acc, leg.names, leg.link))
    for results in (direct, eb):
        assert _coverage(results, leg.delta_b, iid=False) >= COVERAGE_MIN
        # The iid errors ignore the autocorrelation: they are several times too small.
        assert _coverage(results, leg.delta_b, iid=True) < 0.9
        assert results[0].n_batches >= 20


def test_rank_deficiency_is_reported_by_name(model: pin.Model, leg: Leg) -> None:
    # Joint 4 locked: its friction columns q̇4 and sgn q̇4 are zero; link 4's inertia partly
    # merges into link 3. The base set is the moving leg's (32 parameters, Table I).
    q, v, a = _trajectory(np.random.default_rng(0), lock_last=True)
    W, tau = _rows(model, q, v, a)
    independent, _, _ = _reduce(leg.W_full, _standard_parameters(model))
    W_b = W[:, :, independent]
    fv4, fc4 = (leg.names[int(np.flatnonzero(independent == c)[0])] for c in (46, 47))
    acc = _accumulate(W_b, tau)
    for result in (solve_direct(acc, leg.names), solve_eb(acc, leg.names, leg.link)):
        lost = {n for n, ok in zip(leg.names, result.identifiable, strict=True) if not ok}
        assert {fv4, fc4} <= lost
        assert any(fv4 in w and fc4 in w and "not identifiable" in w for w in result.warnings)
        assert np.all(np.isnan(result.estimates[~result.identifiable]))
        # What remains estimable is determined exactly by exact data.
        ok = result.identifiable
        assert _relative_error(result.estimates[ok], leg.delta_b[ok]) < EXACT_RTOL
        np.testing.assert_allclose(predict(W_b, result.fitted_parameters), tau, atol=1e-8)
    with pytest.raises(IdentificationError) as info:
        solve_direct(acc, leg.names, on_rank_deficiency="raise")
    assert {fv4, fc4} <= set(info.value.parameters)


def test_eb_defers_and_promotes_mislabelled_parameters(leg: Leg) -> None:
    acc = _accumulate(leg.W_b, leg.tau)
    link = leg.link.copy()
    late = int(np.flatnonzero(leg.link == 3)[0])  # labelled 4: zero column in row 4
    early = int(np.flatnonzero(leg.link == 4)[0])  # labelled 3: appears in row 4
    link[late], link[early] = 4, 3
    result = solve_eb(acc, leg.names, link)
    assert any(leg.names[late] in w and "deferred to joint 3" in w for w in result.warnings)
    assert any(leg.names[early] in w and "Theorem 1" in w for w in result.warnings)
    assert leg.names[late] in result.steps[2] and leg.names[early] in result.steps[3]
    assert _relative_error(result.estimates, leg.delta_b) < EXACT_RTOL


def test_invalid_inputs_raise_identification_errors(leg: Leg) -> None:
    acc = LimbAccumulator(N_JOINTS, leg.delta_b.size)
    with pytest.raises(IdentificationError, match="no samples"):
        solve_direct(acc, leg.names)
    with pytest.raises(IdentificationError, match="shape"):
        acc.add(leg.W_b[:, :3], leg.tau[:, :3])
    bad = leg.tau[:10].copy()
    bad[3, 1] = np.nan
    with pytest.raises(IdentificationError, match="NaN"):
        acc.add(leg.W_b[:10], bad)
    acc.add(leg.W_b, leg.tau)
    with pytest.raises(IdentificationError, match="names"):
        solve_direct(acc, leg.names[:-1])
    with pytest.raises(IdentificationError, match="links"):
        solve_eb(acc, leg.names, np.full(leg.delta_b.size, 5))
