"""The ``consistent`` method: pseudo-inertia checks against pinocchio, and the estimates on the
shipped paper16 logs against the simulator's truth and against ``direct`` on the same rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from benchmarks.limb_capture import LimbRun, analyze_limbs
from legid.errors import IdentificationError
from legid.identification.consistent import (
    WEIGHT_RANGE,
    ConsistentResult,
    reduced_system,
    solve_consistent,
)
from legid.identification.consistent_problem import ConvexProgram, StandardLayout
from legid.identification.direct import stacked_system, weighted_rows
from legid.identification.pseudo_inertia import (
    check_body,
    from_pseudo_inertia,
    inertia_tensor,
    log_det_divergence,
    pseudo_inertia,
)
from legid.identification.uncertainty import leave_one_out_factors
from legid.options import AnalysisOptions

ROOT = Path(__file__).resolve().parents[1]
IDEAL = ROOT / "recordings" / "paper16_hang.mcap"
REALISTIC = ROOT / "recordings" / "paper16_hang_realistic.mcap"


def random_body(rng: np.random.Generator) -> np.ndarray:
    """φ (10,) of a random consistent body: mass, CoM, principal moments, rotation."""
    m = rng.uniform(0.5, 5.0)
    c = rng.normal(0, 0.1, 3)
    s = rng.uniform(1e-4, 1e-2, 3)  # second moments about the CoM along principal axes
    moments = np.array([s[1] + s[2], s[0] + s[2], s[0] + s[1]]) * m
    rotation = pin.Quaternion(*rng.normal(size=4)).normalized().matrix()
    inertia = pin.Inertia(m, c, rotation @ np.diag(moments) @ rotation.T)
    return np.asarray(inertia.toDynamicParameters())


def cad_prior(run: LimbRun, seed: int, off: tuple[float, float] = (0.2, 0.25)) -> np.ndarray:
    """The truth with every body's mass and inertia about its CoM scaled by 1 ± U(off)."""
    rng = np.random.default_rng(seed)
    layout = StandardLayout.from_names(run.base.standard_names)
    assert run.truth is not None
    prior = run.truth.copy()
    for index in layout.inertial:
        phi = prior[index]
        m, c = phi[0], phi[1:4] / phi[0]
        shift = float(c @ c) * np.eye(3) - np.outer(c, c)
        inertia_c = inertia_tensor(phi) - m * shift
        a, b = rng.choice([-1.0, 1.0], 2) * rng.uniform(*off, 2)
        m2 = m * (1 + a)
        inertia = inertia_c * (1 + b) + m2 * shift
        prior[index] = [m2, *(m2 * c), inertia[0, 0], inertia[0, 1], inertia[1, 1],
                        inertia[0, 2], inertia[1, 2], inertia[2, 2]]
    return prior


# ---------------------------------------------------------------------- pseudo-inertia
def test_pseudo_inertia_is_pinocchios() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        phi = random_body(rng)
        J = pin.PseudoInertia.FromDynamicParameters(phi).toMatrix()
        np.testing.assert_allclose(pseudo_inertia(phi), J, rtol=0, atol=1e-14)
        np.testing.assert_allclose(from_pseudo_inertia(J), phi, rtol=0, atol=1e-14)
        assert check_body(phi).consistent


def test_consistency_checks_find_each_violation() -> None:
    inertia_c = 0.01 * np.diag([1.0, 1.0, 3.0])  # 1 + 1 < 3: no rigid body has it
    phi = np.asarray(pin.Inertia(2.0, np.array([0.1, 0, 0]), inertia_c).toDynamicParameters())
    checks = check_body(phi)
    assert checks.positive_mass and not checks.triangle and not checks.consistent
    # pinocchio's pseudo-inertia of the same parameters is indefinite: the checks agree.
    assert np.linalg.eigvalsh(pin.PseudoInertia.FromDynamicParameters(phi).toMatrix())[0] < 0
    assert not checks.positive_definite

    negative = random_body(np.random.default_rng(1)) * -1.0
    checks = check_body(negative)
    assert not checks.positive_mass and not checks.consistent

    # A valid tensor about the CoM, but a first moment far outside the body's extent.
    phi = random_body(np.random.default_rng(2))
    phi[1:4] += phi[0] * np.array([2.0, 0.0, 0.0])
    checks = check_body(phi)
    assert checks.positive_mass and not checks.positive_definite and not checks.consistent


def test_divergence_is_zero_at_the_prior_and_frame_invariant() -> None:
    rng = np.random.default_rng(3)
    J0, J = pseudo_inertia(random_body(rng)), pseudo_inertia(random_body(rng))
    assert log_det_divergence(J0, J0) == pytest.approx(0.0, abs=1e-12)
    assert log_det_divergence(J, J0) > 0
    # A rigid change of frame (and of units) acts on J by congruence.
    rotation = pin.Quaternion(*rng.normal(size=4)).normalized().matrix()
    A = np.eye(4)
    A[:3, :3], A[:3, 3] = 3.0 * rotation, rng.normal(size=3)
    assert log_det_divergence(A @ J @ A.T, A @ J0 @ A.T) == pytest.approx(
        log_det_divergence(J, J0), rel=1e-9)
    assert log_det_divergence(-J, J0) == np.inf


# ---------------------------------------------------------------------- on the shipped logs
@pytest.fixture(scope="module")
def ideal() -> LimbRun:
    return analyze_limbs(IDEAL, AnalysisOptions(limbs=("LF",)))[1]["LF"]


@pytest.fixture(scope="module")
def realistic() -> LimbRun:
    return analyze_limbs(REALISTIC, AnalysisOptions(limbs=("LF",)))[1]["LF"]


@pytest.fixture(scope="module")
def realistic_cad(realistic: LimbRun) -> ConsistentResult:
    return solve_consistent(realistic.accumulator, realistic.base, cad_prior(realistic, 7),
                            reference=realistic.direct)


def test_ideal_log_every_base_parameter_within_tolerance(ideal: LimbRun) -> None:
    result = solve_consistent(ideal.accumulator, ideal.base, ideal.regressor.true_parameters(),
                              reference=ideal.direct)
    assert ideal.truth is not None
    true = ideal.base.values(ideal.truth)
    tolerance = np.maximum(0.01 * np.abs(true), 1e-3)
    assert np.all(np.abs(result.result.estimates - true) <= tolerance)
    assert result.consistent
    np.testing.assert_allclose(result.result.estimates, ideal.base.values(result.standard))


def test_realistic_cad_prior(realistic: LimbRun, realistic_cad: ConsistentResult) -> None:
    result = realistic_cad
    assert result.consistent and all(b.triangle_margin > 0 for b in result.bodies)
    layout = StandardLayout.from_names(realistic.base.standard_names)
    assert realistic.truth is not None
    masses, true_masses = result.standard[layout.inertial[:, 0]], realistic.truth[
        layout.inertial[:, 0]]
    assert np.all((masses < 1.5 * true_masses) & (masses > true_masses / 1.5))
    # Held-out torque no worse than 1.1× direct's on any joint (the same samples).
    assert realistic.direct_holdout is not None
    holdout = realistic.holdout_rms(result.result.estimates)
    assert np.all(holdout <= 1.1 * realistic.direct_holdout)


def test_weight_rule(realistic: LimbRun, realistic_cad: ConsistentResult) -> None:
    """Recomputed independently: at the chosen λ the base parameters are within one standard
    error (RMS) of the least-regularized fit, at 10 λ they are not."""
    choice = realistic_cad.weight
    acc, K = realistic.accumulator, realistic.base.combination
    n_rows = acc.n_samples * acc.n_joints
    assert choice.rule == "rms_shift"
    assert WEIGHT_RANGE[0] * n_rows < choice.weight < WEIGHT_RANGE[1] * n_rows
    rows = weighted_rows(acc)
    layout = StandardLayout.from_names(realistic.base.standard_names)
    program = ConvexProgram(layout, realistic_cad.prior, *reduced_system(rows.A, rows.b, K))
    reference = K @ program.solve(WEIGHT_RANGE[0] * n_rows)
    sigma = realistic.direct.std_errors

    def shift(weight: float) -> float:
        return float(np.sqrt(np.mean(((K @ program.solve(weight) - reference) / sigma) ** 2)))

    assert shift(choice.weight) <= 1.0 + 1e-3
    assert shift(10 * choice.weight) > 1.0


def test_jackknife_replicate_is_the_solvers_solution(
    realistic: LimbRun, realistic_cad: ConsistentResult
) -> None:
    """A replicate's Newton solution from θ̂ is the conic solver's on the replicate's rows."""
    acc, K = realistic.accumulator, realistic.base.combination
    rows = weighted_rows(acc)
    assert rows.error_grams is not None
    factors = leave_one_out_factors(acc.batch_factors())[3]
    from legid.identification.direct import corrected_system

    gram = rows.error_grams.sum(axis=0) - rows.error_grams[3]
    R, c = reduced_system(*corrected_system(factors, gram, rows.weights), K)
    layout = StandardLayout.from_names(realistic.base.standard_names)
    program = ConvexProgram(layout, realistic_cad.prior, R, c)
    weight = realistic_cad.weight.weight
    by_newton = program.newton(realistic_cad.standard, weight)
    by_solver = program.solve(weight)
    sigma = realistic_cad.result.std_errors
    assert np.max(np.abs(K @ (by_newton - by_solver)) / sigma) < 1e-3
    assert program.objective(by_newton, weight) <= program.objective(by_solver, weight) + 1e-6
    # Unweighted rows give the same reduced system as the stacked factors.
    A, b = stacked_system(factors, rows.weights)
    R2, c2 = reduced_system(A, b, K)
    theta = realistic_cad.standard
    assert np.sum((R2 @ theta - c2) ** 2) <= np.sum((A @ (K @ theta) - b) ** 2) * (1 + 1e-9)


def test_standard_errors_cover_direct(realistic: LimbRun,
                                      realistic_cad: ConsistentResult) -> None:
    """The estimate's covariance includes the regularization's bias: the truth lies within
    3 reported errors for nearly every base parameter (direct: 31 of 32 here)."""
    assert realistic.truth is not None
    error = realistic_cad.result.estimates - realistic.base.values(realistic.truth)
    assert np.mean(np.abs(error) <= 3 * realistic_cad.result.std_errors) >= 0.9


def test_bad_prior(realistic: LimbRun) -> None:
    with pytest.raises(IdentificationError, match="prior"):
        solve_consistent(realistic.accumulator, realistic.base, np.zeros(3),
                         reference=realistic.direct)
    prior = realistic.regressor.true_parameters()
    layout = StandardLayout.from_names(realistic.base.standard_names)
    prior[layout.inertial[0]] = 0.0  # a massless first body
    result = solve_consistent(realistic.accumulator, realistic.base, prior,
                              reference=realistic.direct, weight=1e3)
    assert result.consistent
    assert any("not physically consistent" in w for w in result.result.warnings)
