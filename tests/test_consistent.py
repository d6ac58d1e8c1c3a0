"""The ``consistent`` method: pseudo-inertia checks against pinocchio, and the estimates of
``legid.analyze`` on the shipped paper16 logs against the simulator's truth and against
``direct`` on the same rows; the solver's weight rule and jackknife on the pipeline's rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import scipy.optimize

import legid
from benchmarks.bench_consistent import REALISTIC_IMU_BIAS, cad_prior, prior_urdf
from legid.analysis import Analysis, LimbAnalysis
from legid.errors import IdentificationError
from legid.identification import LimbAccumulator, solve_direct
from legid.identification.consistent import (
    WEIGHT_RANGE,
    ConsistentResult,
    choose_weight,
    reduced_system,
    solve_consistent,
)
from legid.identification.consistent_problem import ConvexProgram, StandardLayout
from legid.identification.direct import stacked_system, weighted_rows
from legid.identification.pseudo_inertia import (
    check_body,
    from_pseudo_inertia,
    log_det_divergence,
    pseudo_inertia,
)
from legid.identification.standard import StandardEstimate
from legid.identification.uncertainty import leave_one_out_factors
from legid.io import read_recording
from legid.model import RobotModel
from legid.options import AnalysisOptions
from legid.sample_selection import usable_samples
from legid.schema import INERTIAL_PARAMETER_SUFFIXES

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


def identification_rows(analysis: Analysis, name: str) -> LimbAccumulator:
    """The limb's inverse-dynamics rows of the identification part, on the samples the pipeline
    identifies on (plain rows: no errors-in-variables Grams), from the conditioned signals."""
    limb = analysis.limbs[name]
    signals = analysis.whole("identification rows").signals
    dynamics = limb.dynamics
    mask = usable_samples(signals, dynamics.columns, limb=name, options=analysis.options,
                          rate_hz=analysis.setup.rate_hz)
    mask[analysis.n_identification:] = False  # (N, n): each joint's own rows
    index = np.flatnonzero(mask.any(axis=1))
    acc = LimbAccumulator(len(dynamics.columns), len(limb.base.names))
    for start in range(0, index.size, 4096):
        rows = index[start:start + 4096]
        acc.add(dynamics.base_rows(signals, rows), signals.tau[rows][:, dynamics.columns],
                mask=mask[rows])
    return acc


def standard_of(limb: LimbAnalysis) -> StandardEstimate:
    standard = limb.methods["consistent"].result.standard
    assert standard is not None
    return standard


def true_standard(analysis: Analysis, names: tuple[str, ...]) -> np.ndarray:
    truth = analysis.setup.log.truth
    assert truth is not None
    return np.array([float(truth[n]) for n in names])


def assert_physical(phi: np.ndarray) -> None:
    """m > 0, pseudo-inertia positive definite (pinocchio's), triangle inequalities of the
    principal moments about the CoM (numpy), computed apart from legid's checks."""
    assert phi[0] > 0
    assert np.linalg.eigvalsh(pin.PseudoInertia.FromDynamicParameters(phi).toMatrix())[0] > 0
    inertia = pin.Inertia.FromDynamicParameters(phi)
    moments = np.linalg.eigvalsh(inertia.inertia)  # about the centre of mass
    assert np.all(moments > 0)
    assert np.all(moments.sum() - 2 * moments > 0)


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
def ideal() -> Analysis:
    return legid.analyze(IDEAL, AnalysisOptions(methods=("direct", "consistent")))


@pytest.fixture(scope="module")
def cad_urdf(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """paper16's URDF with a CAD-like prior: every body 20–25 % off in mass and inertia."""
    recording = read_recording(REALISTIC)
    assert recording.urdf is not None and recording.truth is not None
    names = tuple(RobotModel.from_urdf(recording.urdf).standard_parameters())
    values = cad_prior(np.array([recording.truth[n] for n in names]), names, 7)
    return prior_urdf(recording.urdf, names, values, tmp_path_factory.mktemp("prior") / "cad.urdf")


@pytest.fixture(scope="module")
def realistic(cad_urdf: Path) -> Analysis:
    """The shipped realistic log, limb LF, CAD-like prior, the IMU-bias term."""
    return legid.analyze(REALISTIC, AnalysisOptions(
        limbs=("LF",), methods=("direct", "consistent"), prior_urdf=str(cad_urdf),
        imu_bias_std=REALISTIC_IMU_BIAS))


@pytest.fixture(scope="module")
def realistic_cad(realistic: Analysis) -> ConsistentResult:
    """The solver on the realistic log's rows (plain) with the same CAD prior."""
    limb = realistic.limbs["LF"]
    return solve_consistent(identification_rows(realistic, "LF"), limb.base,
                            standard_of(limb).prior)


def test_ideal_log_every_base_parameter_within_tolerance(ideal: Analysis) -> None:
    """Through the pipeline, every limb: as direct, every base parameter within
    max(1 %, 1e-3) of the simulator's truth, every body physically consistent."""
    assert set(ideal.limbs) == {"LF", "RF", "LH", "RH"}
    for limb in ideal.limbs.values():
        assert limb.true_values is not None
        tolerance = np.maximum(0.01 * np.abs(limb.true_values), 1e-3)
        for method in ("direct", "consistent"):
            estimates = limb.methods[method].result.estimates
            assert np.all(np.abs(estimates - limb.true_values) <= tolerance), method
        standard = standard_of(limb)
        np.testing.assert_allclose(limb.methods["consistent"].result.estimates,
                                   limb.base.values(standard.values), rtol=0, atol=1e-12)
        for index in StandardLayout.from_names(standard.names).inertial:
            assert_physical(standard.values[index])
        assert standard.consistent and limb.methods["consistent"].holdout_rms is not None


def test_pipeline_rows_are_directs(ideal: Analysis) -> None:
    """The rows rebuilt here from the conditioned signals give the pipeline's direct estimate
    (the ideal log has no encoder grid: no errors-in-variables term), so the solver tests
    below run on the pipeline's rows."""
    limb = ideal.limbs["LF"]
    direct = solve_direct(identification_rows(ideal, "LF"), limb.base.names)
    np.testing.assert_allclose(direct.estimates, limb.methods["direct"].result.estimates,
                               rtol=1e-9, atol=1e-12)


def test_realistic_cad_prior(realistic: Analysis) -> None:
    """Realistic sensors, a prior 20–25 % off: every body consistent, every mass within 1.5× of
    its truth, held-out torque ≤ 1.1× direct's per joint on the same samples."""
    limb = realistic.limbs["LF"]
    standard = standard_of(limb)
    layout = StandardLayout.from_names(standard.names)
    for index in layout.inertial:
        assert_physical(standard.values[index])
    truth = true_standard(realistic, standard.names)
    masses, true_masses = standard.values[layout.inertial[:, 0]], truth[layout.inertial[:, 0]]
    assert np.all((masses < 1.5 * true_masses) & (masses > true_masses / 1.5))
    prior_masses = standard.prior[layout.inertial[:, 0]]
    assert np.all(np.abs(prior_masses / true_masses - 1) >= 0.2 - 1e-12)  # the prior is off
    direct, consistent = limb.methods["direct"], limb.methods["consistent"]
    assert direct.holdout_rms is not None and consistent.holdout_rms is not None
    assert np.all(consistent.holdout_rms <= 1.1 * direct.holdout_rms)
    # The standard errors (jackknife, regularization bias, IMU biases) cover the truth.
    assert limb.true_values is not None
    error = consistent.result.estimates - limb.true_values
    assert np.mean(np.abs(error) <= 3 * consistent.result.std_errors) >= 0.9


def test_imu_bias_term_enters_consistent_errors(realistic: Analysis, cad_urdf: Path) -> None:
    """With `imu_bias_std` the consistent estimate's covariance grows by the effect of every
    bias shift (refitted at the same weight), its estimates stay."""
    plain = legid.analyze(REALISTIC, AnalysisOptions(  # (0, 0): not the log's metadata σ
        limbs=("LF",), methods=("direct", "consistent"), prior_urdf=str(cad_urdf),
        imu_bias_std=(0.0, 0.0)))
    with_bias = realistic.limbs["LF"].methods["consistent"].result
    without = plain.limbs["LF"].methods["consistent"].result
    np.testing.assert_allclose(with_bias.estimates, without.estimates, rtol=0, atol=0)
    assert np.all(with_bias.std_errors >= without.std_errors * (1 - 1e-12))
    assert np.any(with_bias.std_errors > 1.05 * without.std_errors)


def test_weight_rule(realistic: Analysis, realistic_cad: ConsistentResult) -> None:
    """Recomputed independently, with the conic solver: at the chosen λ the data term rises
    above its least-regularized value by at most n·κ (the base parameters within one standard
    error, RMS over their confidence ellipsoid's principal directions), at 1.1 λ by more."""
    choice = realistic_cad.weight
    acc = identification_rows(realistic, "LF")
    base = realistic.limbs["LF"].base
    K = base.combination
    n_rows = int(acc.joint_rows.sum())  # every joint's own rows
    assert choice.rule == "shift_bound"
    assert WEIGHT_RANGE[0] * n_rows < choice.weight < WEIGHT_RANGE[1] * n_rows
    rows = weighted_rows(acc)
    layout = StandardLayout.from_names(base.standard_names)
    program = ConvexProgram(layout, realistic_cad.prior, *reduced_system(rows.A, rows.b, K))
    direct = solve_direct(acc, base.names)
    sigma = direct.std_errors
    # κ from direct's own iid errors (unit-variance weighted residuals: σ² = diag (AᵀA)⁻¹).
    iid = np.sqrt(np.diag(np.linalg.inv(rows.A.T @ rows.A)))
    threshold = sigma.size * np.median((sigma / iid) ** 2)
    floor = np.sum((program.R @ program.solve(WEIGHT_RANGE[0] * n_rows) - program.c) ** 2)

    def rise(weight: float) -> float:
        return float(np.sum((program.R @ program.solve(weight) - program.c) ** 2) - floor)

    assert rise(choice.weight) <= threshold * (1 + 1e-3)
    assert rise(1.1 * choice.weight) > threshold
    assert choice.shift == pytest.approx(np.sqrt(rise(choice.weight) / threshold), rel=1e-3)


def test_weight_rule_on_a_body_seen_through_its_mass() -> None:
    """One body whose rows see only its mass (data w·(m − m_d)², standard error σ): the
    divergence minimized over the unseen parameters is r − log r − 1 in r = m/m₀ (J⁻¹ = J₀⁻¹ +
    μ e₄e₄ᵀ), so θ(λ) has m solving 2w(m − m_d) + λ(1/m₀ − 1/m) = 0, and the rule's λ is the one
    whose m has w(m − m_d)² = w(m_ref − m_d)² + wσ² (n = 1, κ = wσ²)."""
    w, m_d, sigma = 1e4, 2.0, 0.05
    rng = np.random.default_rng(3)
    prior = random_body(rng)
    prior = prior / prior[0]  # m₀ = 1 kg (a scaled body is a body)
    m0 = prior[0]
    names = tuple(f"body.{s}" for s in INERTIAL_PARAMETER_SUFFIXES)
    layout = StandardLayout.from_names(names)
    R = np.zeros((10, 10))
    R[0, 0] = np.sqrt(w)
    c = np.zeros(10)
    c[0] = np.sqrt(w) * m_d
    program = ConvexProgram(layout, prior, R, c)
    K = np.eye(10)[:1]
    n_rows = 1000

    def weight_of(m: float) -> float:
        return 2 * w * (m_d - m) / (1 / m0 - 1 / m)

    low = WEIGHT_RANGE[0] * n_rows
    m_ref = scipy.optimize.brentq(lambda m: weight_of(m) - low, m0 + 1e-9, m_d)
    m_star = m_d - np.sqrt((m_ref - m_d) ** 2 + sigma**2)
    expected = weight_of(m_star)
    theta_ref = program.solve(low)
    assert theta_ref[0] == pytest.approx(m_ref, rel=1e-6)
    choice, theta = choose_weight(program, K, np.array([sigma]), np.array([[w]]), n_rows,
                                  theta_ref)
    # Six bisections of a decade: within a factor 10^(1/64) below the exact λ.
    assert expected / 10 ** (1 / 64) <= choice.weight <= expected * (1 + 1e-6)
    assert choice.shift <= 1.0 and choice.shift > 0.9
    assert theta[0] == pytest.approx(scipy.optimize.brentq(
        lambda m: weight_of(m) - choice.weight, m0 + 1e-9, m_d), rel=1e-6)
    assert check_body(theta).consistent


def test_jackknife_replicate_is_the_solvers_solution(
    realistic: Analysis, realistic_cad: ConsistentResult
) -> None:
    """A replicate's Newton solution from θ̂ is the conic solver's on the replicate's rows."""
    acc = identification_rows(realistic, "LF")
    base = realistic.limbs["LF"].base
    K = base.combination
    rows = weighted_rows(acc)
    factors = leave_one_out_factors(acc.batch_factors())[3]
    A, b = stacked_system(factors, rows.weights)
    R, c = reduced_system(A, b, K)
    layout = StandardLayout.from_names(base.standard_names)
    program = ConvexProgram(layout, realistic_cad.prior, R, c)
    weight = realistic_cad.weight.weight
    by_newton = program.newton(realistic_cad.standard, weight)
    by_solver = program.solve(weight)
    sigma = realistic_cad.result.std_errors
    assert np.max(np.abs(K @ (by_newton - by_solver)) / sigma) < 1e-3
    assert program.objective(by_newton, weight) <= program.objective(by_solver, weight) + 1e-6
    # The reduced system has the rows' residual (up to a constant).
    theta = realistic_cad.standard
    assert np.sum((R @ theta - c) ** 2) <= np.sum((A @ (K @ theta) - b) ** 2) * (1 + 1e-9)


def test_bad_prior(realistic: Analysis) -> None:
    acc = identification_rows(realistic, "LF")
    limb = realistic.limbs["LF"]
    with pytest.raises(IdentificationError, match="prior"):
        solve_consistent(acc, limb.base, np.zeros(3))
    prior = standard_of(limb).prior.copy()
    layout = StandardLayout.from_names(limb.base.standard_names)
    prior[layout.inertial[0]] = 0.0  # a massless first body
    result = solve_consistent(acc, limb.base, prior, weight=1e3)
    assert result.consistent
    assert any("not physically consistent" in w for w in result.result.warnings)


def test_streamed_log_gives_the_whole_log_estimate(realistic: Analysis, cad_urdf: Path) -> None:
    """Block by block (``stream='on'``) the consistent estimate, its errors and its held-out
    torques are the whole log's: the same rows reach the same solver."""
    streamed = legid.analyze(REALISTIC, AnalysisOptions(
        limbs=("LF",), methods=("direct", "consistent"), prior_urdf=str(cad_urdf),
        imu_bias_std=REALISTIC_IMU_BIAS, stream="on", block_samples=2 * 4096))
    whole, blocks = (a.limbs["LF"].methods["consistent"] for a in (realistic, streamed))
    np.testing.assert_allclose(blocks.result.estimates, whole.result.estimates, rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(blocks.result.std_errors, whole.result.std_errors, rtol=1e-6)
    assert whole.holdout_rms is not None and blocks.holdout_rms is not None
    np.testing.assert_allclose(blocks.holdout_rms, whole.holdout_rms, rtol=1e-9)
