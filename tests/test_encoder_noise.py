"""Errors in variables from the encoders: the grid step is found, the filter's noise gain matches
a Monte-Carlo of filtered quantisation-like noise, corrected least squares removes the
attenuation bias that plain least squares has, and constant IMU biases widen the standard
errors of the parameters they move."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legid import AnalysisOptions, analyze
from legid.encoder_noise import (
    VELOCITY_DERIVATIVE,
    VELOCITY_FROM_DIFFERENCES,
    derivative_noise_gain,
    quantization_step,
)
from legid.errors import IdentificationError
from legid.identification import LimbAccumulator, solve_direct, solve_eb
from legid.signals import FilterSettings, SavgolSettings, differentiate, smooth

RATE_HZ = 1000.0
STEP = 2 * np.pi / 2**19


def test_the_grid_step_of_quantised_positions_is_found() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(5000) / RATE_HZ
    exact = np.column_stack([0.3 * np.sin(2 * np.pi * f * t) for f in (0.5, 0.8, 1.3)])
    offset = rng.uniform(0, STEP, size=3)  # an encoder zero that is not on the grid
    measured = np.round((exact + offset) / STEP) * STEP - offset
    np.testing.assert_allclose(quantization_step(measured), STEP, rtol=1e-6)
    assert np.all(quantization_step(exact) == 0.0)  # floats off any grid: no step


@pytest.mark.parametrize(("bits", "gear"), [(17, 9.0), (19, 1.0), (21, 1.0)])
def test_the_grid_step_survives_float32_storage_and_a_gear_ratio(bits: int, gear: float) -> None:
    """An encoder (motor-side through a gear, or joint-side), logged as float32 by a driver: the
    positions are off any float64 grid by the storage's rounding (up to 0.04 of a step here),
    yet the step is found."""
    step = 2 * np.pi / 2**bits / gear
    t = np.arange(5000) / RATE_HZ
    exact = np.column_stack([0.8 + 0.3 * np.sin(2 * np.pi * f * t) for f in (0.5, 0.8, 1.3)])
    stored = (np.round(exact / step) * step).astype(np.float32).astype(np.float64)
    np.testing.assert_allclose(quantization_step(stored), step, rtol=1e-3)


def test_a_constant_speed_or_noisy_position_is_not_a_grid() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(5000) / RATE_HZ
    ramp = (0.2 * t)[:, None]  # every difference equal: one multiple only
    noisy = 0.3 * np.sin(2 * np.pi * 0.7 * t)[:, None] + rng.normal(0, 1e-5, (t.size, 1))
    assert quantization_step(np.hstack([ramp, noisy])).tolist() == [0.0, 0.0]


@pytest.mark.parametrize(("settings", "source"), [
    (SavgolSettings(window_s=0.037, polyorder=7), VELOCITY_FROM_DIFFERENCES),
    (SavgolSettings(window_s=0.051, polyorder=5), VELOCITY_DERIVATIVE),
])
def test_noise_gain_matches_a_monte_carlo_of_filtered_white_noise(
    settings: FilterSettings, source: str
) -> None:
    """The gain comes from the filter's impulse response; here white noise of variance step²/12
    goes through the same filter and the sample covariance of (δq̇, δq̈) is compared."""
    rng = np.random.default_rng(1)
    n = 200_000
    e = rng.uniform(-STEP / 2, STEP / 2, size=(n, 1))
    d = differentiate(e, RATE_HZ, settings)
    if source == VELOCITY_FROM_DIFFERENCES:
        v = np.zeros_like(e)
        v[1:] = np.diff(e, axis=0) * RATE_HZ
        dq_error = smooth(v, RATE_HZ, settings)[:, 0]
    else:
        dq_error = d.first[:, 0]
    inner = slice(1000, n - 1000)  # away from the filter's edges
    samples = np.stack([dq_error[inner], d.second[inner, 0]])
    measured = np.cov(samples)
    expected = STEP**2 / 12 * derivative_noise_gain(settings, RATE_HZ, source)
    # 2e5 correlated samples (filter support ~50): the variances agree to a few percent.
    np.testing.assert_allclose(np.diag(measured), np.diag(expected), rtol=0.05)
    corr = measured[0, 1] / np.sqrt(measured[0, 0] * measured[1, 1])
    corr_expected = expected[0, 1] / np.sqrt(expected[0, 0] * expected[1, 1])
    assert abs(corr - corr_expected) < 0.05


def test_corrected_least_squares_removes_the_attenuation_bias() -> None:
    """y = a·x + b·1 with x observed with white error of known variance: plain least squares
    shrinks a by var(x)/(var(x)+σ²); the corrected solve (error rows E, E Eᵀ = σ²) does not."""
    rng = np.random.default_rng(2)
    n, a, b, sigma = 40_000, 2.0, 0.5, 0.6
    x = rng.normal(0.0, 1.0, n)
    y = a * x + b + rng.normal(0.0, 0.05, n)
    x_seen = x + rng.normal(0.0, sigma, n)
    W = np.stack([x_seen, np.ones(n)], axis=-1)[:, None, :]  # (N, 1 joint, 2 params)
    errors = np.zeros((n, 1, 2, 1))
    errors[:, 0, 0, 0] = sigma  # the error of column 0 only
    plain, corrected = LimbAccumulator(1, 2), LimbAccumulator(1, 2)
    for rows in np.array_split(np.arange(n), 16):
        plain.add(W[rows], y[rows, None])
        corrected.add(W[rows], y[rows, None], errors[rows])
    a_plain = solve_direct(plain, ["a", "b"]).estimates[0]
    fit = solve_direct(corrected, ["a", "b"])
    attenuation = 1.0 / (1.0 + sigma**2)
    assert abs(a_plain - a * attenuation) < 0.03  # the textbook bias, 0.53 here
    assert abs(fit.estimates[0] - a) < 3 * fit.std_errors[0] + 1e-3
    assert abs(fit.estimates[0] - a) < 0.1 * abs(a_plain - a)


def test_eb_corrects_the_attenuation_bias_step_by_step() -> None:
    """Two joints, E-B order: joint 2's row holds only p₂, seen through a column observed with
    white error σ (attenuated by 1/(1+σ²) in plain least squares); joint 1's row holds p₁ and
    p₂. The corrected recursion finds both; the plain one carries p₂'s bias into p₁."""
    rng = np.random.default_rng(3)
    n, p1, p2, sigma = 40_000, 1.5, 2.0, 0.6
    x1, x2, e = (rng.normal(0.0, 1.0, n) for _ in range(3))
    z = 0.8 * x1 + 0.6 * e  # correlated with x₁: p₂'s error moves p₁ by 0.8 of it
    x2_seen = x2 + rng.normal(0.0, sigma, n)
    W = np.zeros((n, 2, 2))
    W[:, 0, 0], W[:, 0, 1] = x1, z  # joint 1: p₁ x₁ + p₂ z
    W[:, 1, 1] = x2_seen  # joint 2: p₂ x₂
    y = np.stack([p1 * x1 + p2 * z, p2 * x2], axis=-1) + rng.normal(0.0, 0.05, (n, 2))
    errors = np.zeros((n, 2, 2, 1))
    errors[:, 1, 1, 0] = sigma
    plain, corrected = LimbAccumulator(2, 2), LimbAccumulator(2, 2)
    for rows in np.array_split(np.arange(n), 16):
        plain.add(W[rows], y[rows])
        corrected.add(W[rows], y[rows], errors[rows])
    names, links = ["p1", "p2"], [1, 2]
    biased = solve_eb(plain, names, links).estimates
    fit = solve_eb(corrected, names, links)
    assert abs(biased[1] - p2 / (1.0 + sigma**2)) < 0.03  # the textbook bias at step 2
    assert abs(biased[0] - p1 - 0.8 * (p2 - biased[1])) < 0.03  # carried into step 1 by z
    assert np.all(np.abs(fit.estimates - [p1, p2]) < 3 * fit.std_errors + 1e-3)
    assert np.all(np.abs(fit.estimates - [p1, p2]) < 0.1 * np.abs(biased - [p1, p2]))
    assert not any("fell back" in w for w in fit.warnings)


@pytest.fixture(scope="module")
def realistic_log(realistic_hang: Path) -> Path:
    return realistic_hang


def test_imu_biases_widen_the_standard_errors_they_concern(realistic_log: Path) -> None:
    """A 1 mg accelerometer bias tilts gravity by 1e-3 rad: the first moments' standard errors
    must grow over a zero bias; by default the log's own σ (the recorder's realistic profile:
    0.05 °/s, 1 mg) is used (issue 14 item 5). Propagated, not estimated (``accel_bias="off"``;
    estimated: ``tests/test_accel_bias.py``)."""
    plain = analyze(realistic_log, AnalysisOptions(
        limbs=("LF",), methods=("direct", "eb"), imu_bias_std=(0.0, 0.0),
        accel_bias="off")).limbs["LF"]
    default = analyze(realistic_log, AnalysisOptions(
        limbs=("LF",), methods=("direct", "eb"), accel_bias="off")).limbs["LF"]
    biased = analyze(realistic_log, AnalysisOptions(
        limbs=("LF",), methods=("direct", "eb"), accel_bias="off",
        imu_bias_std=(0.05 * np.pi / 180, 1e-3 * 9.80665))).limbs["LF"]
    for method in ("direct", "eb"):
        se0 = plain.methods[method].result.std_errors
        se = biased.methods[method].result.std_errors
        np.testing.assert_allclose(default.methods[method].result.std_errors, se, rtol=1e-12)
        # the same estimate: with a σ the measured rows are a column map of the wide
        # accumulator (``legid.accel_bias``), equal to round-off (was bitwise)
        moved = biased.methods[method].result.estimates - plain.methods[method].result.estimates
        assert np.max(np.abs(moved) / se0) < 1e-8
        assert np.all(se >= se0 - 1e-15)
        assert np.max(se / se0) > 2.0, method


def test_the_analysis_reports_the_encoder_step_it_corrected_for(realistic_log: Path) -> None:
    from legid.json_output import to_document

    analysis = analyze(realistic_log, AnalysisOptions(limbs=("LF",), methods=("direct",)))
    assert set(analysis.setup.encoder_step) == set(analysis.inputs.signals.joint_names)
    np.testing.assert_allclose(list(analysis.setup.encoder_step.values()), STEP, rtol=1e-6)
    assert to_document(analysis)["signals"]["encoder_step_rad"] == analysis.setup.encoder_step
    off = analyze(realistic_log, AnalysisOptions(limbs=("LF",), methods=("direct",),
                                                 encoder_resolution=0))
    assert off.setup.encoder_step == {}
    corrected = analysis.limbs["LF"].methods["direct"].result.estimates
    plain = off.limbs["LF"].methods["direct"].result.estimates
    assert not np.allclose(corrected, plain)  # the correction does something


def test_the_cheap_error_rows_match_the_full_ones(
    realistic_log: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Error rows on every 16th sample and for the q̈ error only (the pipeline's default) give
    the estimates and standard errors of the full evaluation (every sample, q̇ and q̈ errors):
    the Gram is a smooth sum over the trajectory and the q̇ error moves torques ~100× less.
    Measured on 20 s logs: < 0.01 σ and < 0.4 %; 0.05 σ and 2 % leave room for a 10 s log."""
    import legid.limb_identification as identification

    options = AnalysisOptions(limbs=("LF",), methods=("direct",))
    cheap = analyze(realistic_log, options).limbs["LF"].methods["direct"].result
    monkeypatch.setattr(identification, "ERROR_ROW_STRIDE", 1)
    monkeypatch.setattr(identification, "ERROR_VELOCITY_TERMS", True)
    full = analyze(realistic_log, options).limbs["LF"].methods["direct"].result
    assert np.max(np.abs(cheap.estimates - full.estimates) / full.std_errors) < 0.05
    np.testing.assert_allclose(cheap.std_errors, full.std_errors, rtol=0.02)


@pytest.mark.parametrize("batches", [True, False])
def test_error_rows_of_some_samples_equal_the_rows_with_zeros(batches: bool) -> None:
    """``error_samples``: the error rows of every 16th sample only, the rest implied zero, give
    the error Grams of the full (N, n, p, m) array whose other rows are zero, masks included."""
    rng = np.random.default_rng(4)
    N, n, p, m = 1000, 3, 5, 2
    W, y = rng.normal(size=(N, n, p)), rng.normal(size=(N, n))
    mask = rng.random((N, n)) > 0.3
    dense = np.zeros((N, n, p, m))
    dense[::16] = rng.normal(size=dense[::16].shape)
    full, sparse = LimbAccumulator(n, p, batches=batches), LimbAccumulator(n, p, batches=batches)
    for rows in (slice(0, 100), slice(100, 613), slice(613, N)):
        full.add(W[rows], y[rows], dense[rows], mask=mask[rows])
        picked = np.flatnonzero(np.any(dense[rows] != 0.0, axis=(1, 2, 3)))
        sparse.add(W[rows], y[rows], dense[rows][picked], mask=mask[rows],
                   error_samples=picked)
    np.testing.assert_array_equal(sparse.batch_error_grams(), full.batch_error_grams())
    np.testing.assert_array_equal(sparse.batch_factors(), full.batch_factors())
    assert np.any(full.batch_error_grams() != 0.0)
    with pytest.raises(IdentificationError, match="increasing"):
        sparse.add(W[:10], y[:10], dense[:2], error_samples=np.array([5, 3]))
