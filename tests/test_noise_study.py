"""The noise-study helpers of ``benchmarks/bench_noise.py``: scaled profiles, measurement, bound.

Expected values come from the sensor models' definitions (quantisation step 2π/2^bits, white
noise σ, σ_d = density·√rate), from Monte-Carlo least squares (the Cramér–Rao bound of a linear
Gaussian problem is attained by ordinary least squares) and from the normal distribution's
published quantiles.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from recorder.scenarios import ScenarioConfig, SimulationResult, simulate


def _load_bench() -> object:
    """``benchmarks/bench_noise.py`` by path (``benchmarks`` is not an installed package)."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_noise.py"
    spec = importlib.util.spec_from_file_location("bench_noise", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_noise"] = module  # dataclasses resolve their module by name
    spec.loader.exec_module(module)
    return module


_bench = _load_bench()
REALISTIC = _bench.REALISTIC  # type: ignore[attr-defined]
crb = _bench.crb  # type: ignore[attr-defined]
crb_quantiles = _bench.crb_quantiles  # type: ignore[attr-defined]
error_scale = _bench.error_scale  # type: ignore[attr-defined]
measure = _bench.measure  # type: ignore[attr-defined]
noise_levels = _bench.noise_levels  # type: ignore[attr-defined]
scaled_profile = _bench.scaled_profile  # type: ignore[attr-defined]


def _std_tol(n: int) -> float:
    """Relative tolerance of a standard deviation estimated from n Gaussian samples: 5 of its
    own relative standard errors 1/√(2n)."""
    return 5.0 / np.sqrt(2.0 * n)


@pytest.fixture(scope="module")
def exact() -> SimulationResult:
    return simulate(ScenarioConfig(scenario="hang", profile="ideal", duration_s=0.5))


def test_scaled_profile_changes_one_sensor_only() -> None:
    torque = scaled_profile(REALISTIC, "torque", 3.0)
    assert torque.torque_noise == pytest.approx(3.0 * 0.05)
    assert (torque.encoder_bits, torque.gyro_noise_density, torque.accel_bias) == (
        REALISTIC.encoder_bits, REALISTIC.gyro_noise_density, REALISTIC.accel_bias
    )
    imu = scaled_profile(REALISTIC, "imu", 0.3)
    for field in ("gyro_noise_density", "gyro_bias", "accel_noise_density", "accel_bias"):
        assert getattr(imu, field) == pytest.approx(0.3 * getattr(REALISTIC, field))
    assert imu.torque_noise == REALISTIC.torque_noise
    encoder = scaled_profile(REALISTIC, "encoder", 17)
    assert encoder.encoder_bits == 17 and encoder.torque_noise == REALISTIC.torque_noise
    assert scaled_profile(REALISTIC, "imu", 1.0) is REALISTIC
    with pytest.raises(ValueError, match="unknown sweep"):
        scaled_profile(REALISTIC, "gps", 2.0)


def test_levels_cover_three_sweeps_around_realistic() -> None:
    levels = noise_levels()
    for sweep in ("encoder", "torque", "imu"):
        mine = [lvl for lvl in levels if lvl.sweep == sweep]
        assert len(mine) >= 3
        assert any(lvl.profile is REALISTIC for lvl in mine)


def test_measure_torque_noise_scales(exact: SimulationResult) -> None:
    for factor in (0.3, 3.0):
        prof = scaled_profile(REALISTIC, "torque", factor)
        joints, _ = measure(exact, prof, seed=4)
        assert joints.effort is not None
        noise = joints.effort - exact.tau
        assert np.std(noise) == pytest.approx(factor * 0.05, rel=_std_tol(noise.size))


def test_measure_encoder_quantises_to_the_step(exact: SimulationResult) -> None:
    for bits in (17, 21):
        joints, _ = measure(exact, scaled_profile(REALISTIC, "encoder", bits), seed=1)
        step = 2.0 * np.pi / 2.0**bits
        error = np.abs(joints.position - exact.q)
        assert error.max() <= 0.5 * step * (1 + 1e-9)
        assert error.max() > 0.4 * step  # it does quantise (uniform error over ±step/2)
        np.testing.assert_allclose(joints.position / step, np.round(joints.position / step),
                                   atol=1e-6)


def test_measure_imu_noise_scales_and_draws_are_paired(exact: SimulationResult) -> None:
    rate_hz = 1e9 / float(np.median(np.diff(exact.imu.t_ns)))
    for factor in (0.3, 3.0):
        prof = scaled_profile(REALISTIC, "imu", factor)
        _, imu = measure(exact, prof, seed=2)
        rows = np.searchsorted(exact.joints.t_ns, exact.imu.t_ns)
        gyro = imu.angular_velocity - exact.omega[rows]
        white = gyro - gyro.mean(axis=0)  # the per-axis bias is constant
        expected = prof.gyro_noise_density * np.sqrt(rate_hz)
        assert np.std(white) == pytest.approx(expected, rel=_std_tol(white.size))
    # Changing the torque noise leaves the IMU draws of a seed unchanged (paired levels).
    _, imu_a = measure(exact, scaled_profile(REALISTIC, "torque", 0.3), seed=7)
    _, imu_b = measure(exact, scaled_profile(REALISTIC, "torque", 3.0), seed=7)
    np.testing.assert_array_equal(imu_a.angular_velocity, imu_b.angular_velocity)


def test_error_scale_uses_typical_magnitude_for_near_zero_truths() -> None:
    true = np.array([1.0, -2.0, 1e-4, 0.5])
    kinds = ["mc_x", "mc_z", "mc_y", "fv"]
    typical_mc = np.sqrt((1.0 + 4.0 + 1e-8) / 3.0)  # RMS of the first moments, by hand
    np.testing.assert_allclose(error_scale(true, kinds), [1.0, 2.0, typical_mc, 0.5])


def test_crb_is_the_covariance_of_least_squares() -> None:
    rng = np.random.default_rng(0)
    W = rng.standard_normal((400, 3)) * np.array([1.0, 5.0, 0.2])
    sigma, trials = 0.3, 4000
    noise = sigma * rng.standard_normal((trials, 400))
    estimates = np.linalg.lstsq(W, noise.T, rcond=None)[0].T  # truth 0
    bound = crb(W.T @ W, sigma)
    # Each empirical variance from 4000 trials is within 5·√(2/4000) ≈ 11 % of the bound.
    np.testing.assert_allclose(np.var(estimates, axis=0), np.diag(bound), rtol=_std_tol(trials))


def test_crb_quantiles_match_the_normal_table() -> None:
    cov = np.diag([0.04, 0.01])  # σ = 0.2, 0.1
    scale = np.array([0.2, 0.1])  # unit-σ errors in both
    median, p90 = crb_quantiles(cov, scale)
    # Half-normal quantiles: 0.6745 and 1.6449 (tables of the standard normal); 40,000 draws.
    assert median == pytest.approx(0.6745, rel=0.02)
    assert p90 == pytest.approx(1.6449, rel=0.02)
