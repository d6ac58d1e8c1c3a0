"""The torque sensors' noise floor of the held-out error (``legid.torque_noise``).

Expected values are the noise the test adds itself, filtered by the analysis's own filter
(the realized floor), and the recorder's sensor profile (its torque noise σ).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pybullet_data
import pytest

from legid import AnalysisOptions, analyze
from legid.recording import JointSamples, Recording
from legid.signals import FilterSettings, KalmanSettings, SavgolSettings, condition, smooth
from legid.torque_noise import at_noise_floor, smoothing_gain, torque_noise_floor
from recorder.scenarios import ScenarioConfig, record
from recorder.sensors import PROFILES

RATE = 1000.0
SIGMA = (0.05, 0.02)  # [N·m] the test's torque-sensor noise per joint
SPIRIT40 = Path(pybullet_data.getDataPath()) / "quadruped" / "spirit40.urdf"


def _log(seconds: float, rng: np.random.Generator) -> tuple[Recording, np.ndarray]:
    """Two joints on a slow multisine; torques: dynamics-like terms, Coulomb jumps, noise."""
    t = np.arange(int(seconds * RATE)) / RATE
    q = np.stack([0.6 * np.sin(2 * np.pi * 0.4 * t) + 0.2 * np.sin(2 * np.pi * 1.1 * t),
                  0.8 * np.sin(2 * np.pi * 0.3 * t + 1.0)], axis=1)
    dq = np.gradient(q, 1 / RATE, axis=0)
    clean = 0.3 * np.sin(q) + 0.01 * dq + 0.01 * np.sign(dq)
    noise = rng.normal(size=q.shape) * np.array(SIGMA)
    t_ns = (t * 1e9).astype(np.int64)
    joints = JointSamples(t_ns, ("A", "B"), q, None, clean + noise)
    return Recording(joints, None), noise


@pytest.mark.parametrize("kind", ["savgol", "kalman"])
def test_floor_is_the_sensor_noise_left_by_each_joints_filter(kind: str) -> None:
    recording, noise = _log(60.0, np.random.default_rng(3))
    signals = condition(recording, kind=kind)  # type: ignore[arg-type]
    floor = np.array(torque_noise_floor(recording, signals))
    filtered = np.stack([smooth(noise[:, c], RATE, signals.joint_filter(c)) for c in range(2)],
                        axis=1)
    middle = filtered[5000:-5000]  # away from the filter's edges
    realized = np.sqrt(np.mean(middle**2, axis=0))
    # 50 s of noise filtered over < 1 s: the realized RMS spreads by ~3 %.
    np.testing.assert_allclose(floor, realized, rtol=0.1)
    assert floor[0] > 2 * floor[1]  # each joint its own sensor's σ


def test_no_floor_without_measured_torques() -> None:
    recording, _ = _log(5.0, np.random.default_rng(0))
    j = recording.joints
    bare = Recording(JointSamples(j.t_ns, j.names, j.position, None, None), None,
                     commanded=JointSamples(j.t_ns, j.names, j.position, None, j.effort))
    assert torque_noise_floor(bare, condition(bare)) == ()


@pytest.mark.parametrize("settings", [SavgolSettings(window_s=0.531, polyorder=7),
                                      KalmanSettings.for_cutoff(2.0, RATE, noise_std=1e-4,
                                                                bandwidth_hz=1.0)])
def test_the_floors_band_holds_pure_noise_and_rejects_a_model_error(
        settings: FilterSettings) -> None:
    """Held-out errors that are only filtered noise count as the floor (3σ of the realized
    RMS's spread over the rows); a model error of half the torque RMS on top does not. (Between
    the two it depends on the draw: 2000 rows of noise filtered over 0.5 s hold ~20 independent
    samples, so a floor of 24 % of the RMS hides a model error of 30 % a quarter of the time.)"""
    rng = np.random.default_rng(7)
    rows, trials, sigma, torque_rms = 2000, 300, 0.05, 0.02
    noise = rng.normal(size=(rows + 8000, trials)) * sigma
    filtered = smooth(noise, RATE, settings)[4000:-4000]
    floor = sigma * smoothing_gain(settings, RATE)
    model_error = 0.5 * torque_rms * np.sin(np.linspace(0, 20, rows))[:, None] * np.sqrt(2)

    def share(errors: np.ndarray) -> float:
        rms = np.sqrt(np.mean(errors**2, axis=0))
        return float(np.mean([at_noise_floor(e, torque_rms, floor, rows, settings, RATE, 0.1)
                              for e in rms]))

    assert share(filtered) >= 0.99
    assert share(filtered + model_error) <= 0.01


@functools.cache
def _spirit40(tmp: Path) -> Path:
    path = tmp / "spirit40.mcap"
    record(ScenarioConfig(scenario="hang", profile="realistic", urdf=SPIRIT40, duration_s=12.0,
                          seed=1), path)
    return path


def test_a_light_knees_held_out_error_is_called_the_sensor_noise_floor(
        tmp_path_factory: pytest.TempPathFactory) -> None:
    """spirit40's knees carry ~0.02 N·m against the realistic sensor's 0.05 N·m noise: their
    held-out error is the noise's, and the warning says so instead of blaming the excitation."""
    path = _spirit40(tmp_path_factory.mktemp("spirit"))
    analysis = analyze(path, AnalysisOptions(methods=("direct",)))
    sigma = PROFILES["realistic"].torque_noise
    for limb in analysis.limbs.values():
        assert limb.torque_noise_floor is not None and limb.torque_rms is not None
        for k in range(len(limb.limb.joints)):
            c = limb.dynamics.columns[k]
            gain = smoothing_gain(analysis.setup.joint_settings[c] if analysis.setup.joint_settings
                                  else analysis.setup.settings, analysis.setup.rate_hz)
            # the log's own estimate of its sensor's σ, against the recorder's
            assert limb.torque_noise_floor[k] / gain == pytest.approx(sigma, rel=0.05)
        knee = limb.limb.joints[int(np.argmin(limb.torque_rms))]
        notes = " | ".join(limb.warnings)
        # the knee among the joints the warning lists (another light joint may join it)
        assert "noise floor on " in notes and f" {knee} (direct" in notes, notes
        assert "poorly" not in notes, notes


def test_a_heavy_robots_floor_is_small_and_blames_nothing() -> None:
    """paper16's shipped realistic log: the same sensor σ comes back (4 s of 4th differences:
    ~3 % spread, 3σ allowed) and its joints' torques dwarf the floor: no floor warning."""
    log = Path(__file__).resolve().parents[1] / "recordings" / "paper16_hang_realistic.mcap"
    analysis = analyze(log, AnalysisOptions(methods=("direct",)))
    setup = analysis.setup
    for limb in analysis.limbs.values():
        assert limb.torque_noise_floor is not None and limb.torque_rms is not None
        gain = np.array([smoothing_gain(setup.joint_settings[c] if setup.joint_settings
                                        else setup.settings, setup.rate_hz)
                         for c in limb.dynamics.columns])
        np.testing.assert_allclose(limb.torque_noise_floor / gain,
                                   PROFILES["realistic"].torque_noise, rtol=0.08)
        assert np.all(limb.torque_noise_floor < 0.01 * limb.torque_rms)
    assert not [w for w in analysis.warnings if "noise floor" in w]
