"""``condition`` on synthetic recordings whose derivatives are known analytically."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from legid.errors import SignalError
from legid.recording import ImuSamples, JointSamples, Recording
from legid.signals import SavgolSettings, condition, smooth

RATE_HZ = 1000.0
N = 6000
SIGMA_Q = 1e-4  # [rad] encoder noise
GYRO_DENSITY = 0.014 * np.pi / 180  # [rad/s/√Hz] one-sided noise density of the gyro
GYRO_SIGMA = GYRO_DENSITY * np.sqrt(RATE_HZ / 2)  # its per-sample std at 1 kHz [rad/s]
# Accuracy asked of the conditioned accelerations: 1 % of their RMS (see test_signals_filters).
REL_TOL = 1e-2
TAU_GAIN, TAU_OFFSET = 2.5, 0.3


def _tones(t: np.ndarray, freqs: np.ndarray, amp: float) -> tuple[np.ndarray, ...]:
    """Sum of sines and its first two derivatives, each (N,)."""
    arg = 2 * np.pi * freqs[None, :] * t[:, None] + freqs
    w = 2 * np.pi * freqs
    return (
        amp * np.sin(arg).sum(1), amp * (w * np.cos(arg)).sum(1), -amp * (w**2 * np.sin(arg)).sum(1)
    )


@dataclasses.dataclass
class Truth:
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray


def make_recording(
    *, imu: bool = True, imu_rate_hz: float = 500.0, seed: int = 0
) -> tuple[Recording, Truth]:
    rng = np.random.default_rng(seed)
    t_ns = np.arange(N, dtype=np.int64) * 1_000_000
    t = t_ns * 1e-9
    cols = [_tones(t, np.array([0.5, 1.5, 3.0]) * (j + 1), 0.2) for j in range(3)]
    q, dq, ddq = (np.stack([c[i] for c in cols], 1) for i in range(3))
    qm = q + SIGMA_Q * rng.standard_normal(q.shape)
    joints = JointSamples(
        t_ns=t_ns, names=("a", "b", "c"), position=qm,
        velocity=dq + 1e-3 * rng.standard_normal(q.shape), effort=TAU_GAIN * qm + TAU_OFFSET,
    )
    gyro_cols = [_tones(t, np.array([0.7, 2.0]) * (i + 1), 0.3) for i in range(3)]
    omega = np.stack([c[0] for c in gyro_cols], 1)
    omega_dot = np.stack([c[1] for c in gyro_cols], 1)
    truth = Truth(q, dq, ddq, omega, omega_dot)
    if not imu:
        return Recording(joints=joints, imu=None), truth
    # IMU on its own clock: another rate, offset by 0.3 ms, spanning a bit less than the joints.
    t_imu = np.arange(300_000, t_ns[-1] - 5_000_000, int(1e9 / imu_rate_hz), dtype=np.int64)
    ti = t_imu * 1e-9
    gyro = np.stack([_tones(ti, np.array([0.7, 2.0]) * (i + 1), 0.3)[0] for i in range(3)], 1)
    sigma = GYRO_SIGMA * np.sqrt(imu_rate_hz / RATE_HZ)
    samples = ImuSamples(
        t_ns=t_imu, frame_id="imu_link", orientation_xyzw=None,
        angular_velocity=gyro + sigma * rng.standard_normal(gyro.shape),
        linear_acceleration=np.tile([0.0, 0.0, 9.81], (t_imu.shape[0], 1)),
    )
    return Recording(joints=joints, imu=samples), truth


def _rel_rms(est: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt(np.mean((est - ref) ** 2)) / np.sqrt(np.mean(ref**2)))


@pytest.mark.parametrize("method", ["savgol", "kalman"])
def test_condition_recovers_analytic_derivatives(method: str) -> None:
    rec, truth = make_recording()
    sig = condition(rec, kind=method)
    rows = (sig.t_ns // 1_000_000).astype(int)  # joint sample index of every output row
    assert sig.imu_settings is not None
    n_trim = sig.settings.trim_samples(RATE_HZ)
    # The joint clock is cut to the IMU span (first stamp 0.3 ms, last ≈ N − 5 samples), then
    # the edges are trimmed by the joint filter's trim (the IMU filter's edges are fitted).
    assert rows[0] == 1 + n_trim
    assert sig.q.shape == sig.ddq.shape == sig.tau.shape == (rows.shape[0], 3)
    assert np.array_equal(np.diff(rows), np.ones(rows.shape[0] - 1, dtype=int))
    assert _rel_rms(sig.q, truth.q[rows]) <= REL_TOL
    assert _rel_rms(sig.dq, truth.dq[rows]) <= REL_TOL
    assert _rel_rms(sig.ddq, truth.ddq[rows]) <= REL_TOL
    assert sig.omega is not None and sig.omega_dot is not None and sig.specific_force is not None
    assert _rel_rms(sig.omega, truth.omega[rows]) <= REL_TOL
    # ω̇ is noise-limited: white gyro noise of density d through a differentiator with cutoff
    # f_c has RMS d·2π·√(f_c³/3) (brick wall); the factor 2 covers the real filters' roll-off.
    f_c = sig.imu_settings.cutoff_hz(RATE_HZ)
    noise = 2.0 * GYRO_DENSITY * 2 * np.pi * np.sqrt(f_c**3 / 3)
    err = np.sqrt(np.mean((sig.omega_dot - truth.omega_dot[rows]) ** 2))
    assert err <= noise + REL_TOL * np.sqrt(np.mean(truth.omega_dot[rows] ** 2))
    assert np.allclose(sig.specific_force, [0.0, 0.0, 9.81], atol=1e-9)
    assert sig.imu_frame_id == "imu_link"
    assert sig.t_s[0] == pytest.approx(rows[0] * 1e-3)
    assert any("outside the IMU" in w for w in sig.warnings)


@pytest.mark.parametrize("method", ["savgol", "kalman"])
def test_parallel_filtering_gives_torques_the_same_attenuation(method: str) -> None:
    # τ = a·q_measured + b exactly: a linear filter that passes constants gives τ_f = a·q_f + b.
    rec, _ = make_recording(imu=False)
    sig = condition(rec, kind=method)
    assert np.abs(sig.tau - (TAU_GAIN * sig.q + TAU_OFFSET)).max() <= 1e-9
    assert sig.omega is None and sig.omega_dot is None and sig.specific_force is None


def test_explicit_settings_trim_and_decimation() -> None:
    rec, _ = make_recording(imu=False)
    settings = SavgolSettings(window_s=0.101, polyorder=7)
    sig = condition(rec, settings=settings, trim_s=0.2, decimate=4)
    assert sig.settings is settings
    assert sig.rate_hz == RATE_HZ / 4
    rows = (sig.t_ns // 1_000_000).astype(int)
    assert rows[0] == 200 and rows[-1] <= N - 1 - 200
    assert np.array_equal(np.diff(rows), np.full(rows.shape[0] - 1, 4))
    full = smooth(rec.joints.position, RATE_HZ, settings)
    assert np.array_equal(sig.q, full[rows])


def test_measured_velocity_is_filtered_and_differentiated() -> None:
    rec, truth = make_recording(imu=False)
    sig = condition(rec, use_measured_velocity=True)
    rows = (sig.t_ns // 1_000_000).astype(int)
    assert _rel_rms(sig.dq, truth.dq[rows]) <= REL_TOL
    assert _rel_rms(sig.ddq, truth.ddq[rows]) <= REL_TOL


def test_jittery_clock_is_resampled_with_a_warning() -> None:
    rec, _ = make_recording(imu=False)
    jitter = np.random.default_rng(9).integers(-200_000, 200_000, N)  # ±0.2 ms on 1 ms
    jitter[0] = 0
    t_ns = rec.joints.t_ns + jitter
    t = t_ns * 1e-9
    cols = [_tones(t, np.array([0.5, 1.5, 3.0]) * (j + 1), 0.2) for j in range(3)]
    q = np.stack([c[0] for c in cols], 1)
    joints = JointSamples(t_ns=t_ns, names=("a", "b", "c"), position=q, velocity=None, effort=q)
    sig = condition(Recording(joints=joints, imu=None))
    assert any("resampled onto a uniform" in w for w in sig.warnings)
    steps = np.diff(sig.t_ns)
    assert (steps == steps[0]).all() and abs(steps[0] - 1_000_000) <= 100
    ts = sig.t_ns * 1e-9
    ddq = np.stack([_tones(ts, np.array([0.5, 1.5, 3.0]) * (j + 1), 0.2)[2] for j in range(3)], 1)
    assert _rel_rms(sig.ddq, ddq) <= REL_TOL


def _with_joints(rec: Recording, **changes: object) -> Recording:
    return dataclasses.replace(rec, joints=dataclasses.replace(rec.joints, **changes))


def test_condition_refuses_bad_recordings() -> None:
    rec, _ = make_recording(imu=False)
    q = rec.joints.position.copy()
    q[100, 1] = np.nan
    with pytest.raises(SignalError, match="joint positions has 1 NaN"):
        condition(_with_joints(rec, position=q))
    t = rec.joints.t_ns.copy()
    t[3000:] += 50_000_000  # a 50 ms hole
    with pytest.raises(SignalError, match=r"gap of 51\.000 ms"):
        condition(_with_joints(rec, t_ns=t))
    t = rec.joints.t_ns.copy()
    t[10] = t[9]
    with pytest.raises(SignalError, match="increase strictly"):
        condition(_with_joints(rec, t_ns=t))
    short = _with_joints(
        rec, t_ns=rec.joints.t_ns[:40], position=rec.joints.position[:40],
        velocity=None, effort=rec.joints.effort[:40],
    )
    with pytest.raises(SignalError, match="samples"):
        condition(short)
    with pytest.raises(SignalError, match="no effort"):
        condition(_with_joints(rec, effort=None))
    with pytest.raises(SignalError, match="carry no velocity"):
        condition(_with_joints(rec, velocity=None), use_measured_velocity=True)
    with pytest.raises(SignalError, match="decimate"):
        condition(rec, decimate=0)
