"""``condition``: a Recording's raw streams into filtered signals on one uniform clock.

Order of operations:
1. The joint clock: used as is when every period is within ``MAX_JITTER_FRACTION`` of the
   median; resampled onto a uniform grid (with a warning) when it jitters but has no gap longer
   than ``MAX_GAP_PERIODS`` periods; refused otherwise.
2. The IMU: the joint clock is cut to the time span the IMU covers, and the gyro and the
   specific force are resampled onto it (cubic spline).
3. Settings: given (then one filter serves every stream), or chosen by
   :func:`legid.signals.choose_settings`'s rule: the joint filter from the larger of the
   bandwidths of q̈ and of ω̇ (the gyro on its own clock), so that base motion that reaches the
   torques is not cut; the IMU filter from the bandwidth of ω̇ alone (a gyro is far noisier
   than an encoder, and a cutoff above its band only adds noise to ω̇).
4. Parallel filtering: the joint filter turns q into q, q̇, q̈ and smooths the torques; the IMU
   filter turns the gyro into ω, ω̇ and smooths the specific force. Both are zero-phase and
   pass their bands unattenuated (the cutoff is κ times the band), so both sides of
   H(q, q̇, q̈, ω, ω̇, f)·δ = τ carry the same delay (none) and attenuation.
5. Edge trimming (the joint filter's ``settings.trim_samples``) and optional decimation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.errors import SignalError
from legid.recording import ImuSamples, JointSamples, Recording
from legid.schema import (
    VELOCITY_BACKWARD_DIFFERENCE,
    VELOCITY_CONVENTIONS,
    VELOCITY_INSTANTANEOUS,
    VelocityConvention,
)
from legid.signals._checks import check_finite
from legid.signals.choice import choose_filters, differentiate_columns, smooth_columns
from legid.signals.differentiation import differentiate, smooth
from legid.signals.resample import resample
from legid.signals.settings import FilterKind, FilterSettings, FloatArray

IntArray = NDArray[np.int64]

MAX_JITTER_FRACTION = 0.05
MAX_GAP_PERIODS = 10.0
_NS = 1_000_000_000


@dataclass(frozen=True)
class ConditionedSignals:
    """Filtered signals on one uniform clock, trimmed edges removed.

    Attributes:
        t_ns: (N,) stamps [ns] (absolute, the recording's clock).
        t_s: (N,) time since the recording's first joint stamp [s].
        rate_hz: sample rate of these arrays [Hz] (after decimation).
        joint_names: J names, the column order of the joint arrays.
        q: (N, J) [rad]; dq: (N, J) [rad/s]; ddq: (N, J) [rad/s²].
        tau: (N, J) joint torque [N·m], filtered like q.
        omega: (N, 3) gyro [rad/s] in the IMU frame, or None without IMU.
        omega_dot: (N, 3) angular acceleration [rad/s²] in the IMU frame, or None.
        specific_force: (N, 3) accelerometer [m/s²] in the IMU frame, or None.
        imu_frame_id: the IMU link, or None without IMU.
        settings: the widest joint filter (every joint's, with ``joint_settings`` empty).
        imu_settings: the filter of the IMU signals (ω, ω̇, f), or None without IMU.
        warnings: what was noticed and handled (resampling, trimming, weak excitation...).
        joint_settings: (J,) the filter of each joint's q, q̇, q̈ and τ (its limb's:
            ``legid.signals.choice``); empty: ``settings`` for every joint.
    """

    t_ns: IntArray
    t_s: FloatArray
    rate_hz: float
    joint_names: tuple[str, ...]
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    tau: FloatArray
    omega: FloatArray | None
    omega_dot: FloatArray | None
    specific_force: FloatArray | None
    imu_frame_id: str | None
    settings: FilterSettings
    imu_settings: FilterSettings | None
    warnings: tuple[str, ...] = ()
    joint_settings: tuple[FilterSettings, ...] = ()

    def joint_filter(self, column: int) -> FilterSettings:
        """The filter of joint ``column``'s q, q̇, q̈ and τ."""
        return self.joint_settings[column] if self.joint_settings else self.settings

    def every_filter(self) -> tuple[FilterSettings, ...]:
        """Every filter of these signals (torques, each joint, the IMU)."""
        imu = () if self.imu_settings is None else (self.imu_settings,)
        return (self.settings, *self.joint_settings, *imu)


def _periods(t_ns: IntArray, name: str) -> IntArray:
    if t_ns.shape[0] < 2:
        raise SignalError(f"{name} has {t_ns.shape[0]} sample(s), at least 2 are needed")
    steps = np.diff(t_ns)
    if (steps <= 0).any():
        i = int(np.flatnonzero(steps <= 0)[0])
        raise SignalError(
            f"{name} stamps must increase strictly, found {t_ns[i]} ns then {t_ns[i + 1]} ns at "
            f"sample {i}; sort and de-duplicate them when reading"
        )
    return steps


def _check_gaps(steps: IntArray, t_ns: IntArray, name: str) -> int:
    """Median period [ns]; refuse gaps longer than ``MAX_GAP_PERIODS`` periods."""
    median = float(np.median(steps))
    regular = steps[steps <= 1.5 * median]
    # The mean of the regular steps: unbiased under jitter, unlike the median.
    period = round(float(np.mean(regular)))
    i = int(np.argmax(steps))
    if steps[i] > MAX_GAP_PERIODS * period:
        raise SignalError(
            f"{name} has a gap of {steps[i] * 1e-6:.3f} ms at "
            f"t = {(t_ns[i] - t_ns[0]) * 1e-9:.3f} s "
            f"(period {period * 1e-6:.3f} ms, at most {MAX_GAP_PERIODS:g} periods can be "
            "interpolated); cut the recording around the gap"
        )
    return period


def needs_resampling(t_ns: IntArray) -> bool:
    """Whether ``condition`` resamples a joint clock with these stamps onto a uniform grid
    (some period differs from the mean regular period by more than ``MAX_JITTER_FRACTION``)."""
    t = np.asarray(t_ns, dtype=np.int64)
    steps = np.diff(t)
    if steps.size == 0:
        return False
    regular = steps[steps <= 1.5 * float(np.median(steps))]
    period = round(float(np.mean(regular)))
    return float(np.max(np.abs(steps - period))) / period > MAX_JITTER_FRACTION


def _joint_clock(joints: JointSamples, warnings: list[str]) -> tuple[JointSamples, float]:
    """The joint samples on a uniform clock, and its rate [Hz]."""
    t = np.asarray(joints.t_ns, dtype=np.int64)
    steps = _periods(t, "joint_states")
    period = _check_gaps(steps, t, "joint_states")
    jitter = float(np.max(np.abs(steps - period))) / period
    if not needs_resampling(t):
        return joints, _NS / float(np.mean(steps))
    grid = t[0] + period * np.arange((t[-1] - t[0]) // period + 1, dtype=np.int64)
    warnings.append(
        f"joint stamps jitter by up to {100 * jitter:.0f}% of the {period * 1e-6:.3f} ms period; "
        f"resampled onto a uniform {_NS / period:.1f} Hz clock"
    )

    def on_grid(x: FloatArray | None) -> FloatArray | None:
        return None if x is None else resample(t, x, grid)

    return (
        JointSamples(
            t_ns=grid, names=joints.names, position=resample(t, joints.position, grid),
            velocity=on_grid(joints.velocity), effort=on_grid(joints.effort),
        ),
        _NS / period,
    )


def _torques(
    joints: JointSamples, cmd: JointSamples | None, warnings: list[str]
) -> FloatArray:
    """Measured efforts, or the commanded torques resampled onto the joint clock."""
    if joints.effort is not None:
        return np.asarray(joints.effort, dtype=np.float64)
    if cmd is None or cmd.effort is None:
        raise SignalError(
            "joint_states carry no effort and the log has no commanded torques; identification "
            "needs joint torques: record effort or remap the torque topic"
        )
    missing = [n for n in joints.names if n not in cmd.names]
    if missing:
        raise SignalError(
            f"joint_states carry no effort and commanded torques lack joints {missing}; "
            "record effort for every joint"
        )
    columns = [cmd.names.index(n) for n in joints.names]
    warnings.append("joint_states carry no effort; using the commanded torques")
    t_cmd = np.asarray(cmd.t_ns, dtype=np.int64)
    _periods(t_cmd, "commanded torques")
    return resample(t_cmd, np.asarray(cmd.effort)[:, columns], joints.t_ns)


def _imu_rate(imu: ImuSamples) -> float:
    t = np.asarray(imu.t_ns, dtype=np.int64)
    steps = _periods(t, "imu")
    _check_gaps(steps, t, "imu")
    return _NS / float(np.mean(steps))


def _columns(groups: Sequence[Sequence[str]] | None, names: tuple[str, ...]
             ) -> list[list[int]] | None:
    """The groups' joints as columns of ``names`` (joints not in the log left out)."""
    if groups is None:
        return None
    return [[names.index(j) for j in group if j in names] for group in groups]


def _imu_input(imu: ImuSamples | None) -> tuple[FloatArray, float] | None:
    """The gyro (N, 3) [rad/s] on its own clock and that clock's rate [Hz], or None."""
    if imu is None:
        return None
    return np.asarray(imu.angular_velocity, dtype=np.float64), _imu_rate(imu)


def _half_sample_later(x: FloatArray) -> FloatArray:
    """x at t + dt/2 by linear interpolation (the last sample is kept; edges are trimmed)."""
    y = x.copy()
    y[:-1] = 0.5 * (x[:-1] + x[1:])
    return y


def _half_sample_earlier(x: FloatArray) -> FloatArray:
    """x at t − dt/2 by linear interpolation (the first sample is kept; edges are trimmed)."""
    y = x.copy()
    y[1:] = 0.5 * (x[1:] + x[:-1])
    return y


def condition(
    recording: Recording,
    *,
    kind: FilterKind = "savgol",
    settings: FilterSettings | None = None,
    decimate: int = 1,
    trim_s: float | None = None,
    use_measured_velocity: bool = False,
    velocity_convention: VelocityConvention = VELOCITY_INSTANTANEOUS,
    imu_settings: FilterSettings | None = None,
    joint_settings: Sequence[FilterSettings] | None = None,
    cutoffs: Mapping[str, float] | None = None,
    joint_groups: Sequence[Sequence[str]] | None = None,
) -> ConditionedSignals:
    """Filter and differentiate a recording's joints, torques and IMU on the joint clock.

    Args:
        recording: what ``legid.io`` read.
        kind: the filter, ``"savgol"`` or ``"kalman"``, when ``settings`` is None (ignored
            otherwise).
        settings: an explicit filter for every stream; None chooses a joint and an IMU filter
            by the bandwidth rule.
        decimate: keep every ``decimate``-th sample after filtering (the filter is the
            anti-aliasing low-pass).
        trim_s: time [s] dropped at each edge; None uses ``settings.trim_samples``.
        use_measured_velocity: take q̇ from the log's velocities (filtered) and q̈ as their
            filtered derivative, instead of differentiating q.
        velocity_convention: how the log's velocity-type signals relate in time to positions
            (``legid.schema.META_VELOCITY_CONVENTION``). ``"instantaneous"``: sampled at the
            stamp. ``"backward_difference"``: the mean over the previous interval, half a sample
            late, as a semi-implicit-Euler simulator (PyBullet) integrates and many drives
            report; then q̇ is the log's velocity (filtered; or q's derivative half a sample
            earlier when the log has none), q̈ the second derivative of q at the stamp, ω the
            gyro as logged and ω̇ the gyro's derivative half a sample later, so that every
            signal is the one the dynamics used at that sample (see ``docs/signals.md``).
        imu_settings: the IMU's own filter, with ``settings`` (None: chosen by the bandwidth
            rule of the gyro, as without ``settings``), e.g. what a previous call chose, to
            condition a part of the log alike.
        joint_settings: (J,) each joint's filter, with ``settings`` (None: ``settings`` for
            every joint).
        cutoffs: cutoff frequencies [Hz] that replace the bandwidth rule's choice (without
            ``settings``): ``"joints"`` for every joint, a joint's name for its group's,
            ``"imu"`` for the IMU, also with ``settings`` (``legid.signals.choice``).
        joint_groups: joints that share one filter (each limb's), by name; None: every joint
            one filter (``legid.signals.choice``).

    Raises:
        SignalError: too short, NaNs, non-monotonic stamps, long gaps, no torques, no overlap
            with the IMU, or edges that leave nothing.
    """
    warnings: list[str] = []
    if not isinstance(decimate, int) or decimate < 1:
        raise SignalError(f"decimate must be an integer >= 1, got {decimate!r}")
    joints, rate = _joint_clock(recording.joints, warnings)
    t_ns = np.asarray(joints.t_ns, dtype=np.int64)
    q = np.asarray(joints.position, dtype=np.float64)
    tau = _torques(joints, recording.commanded, warnings)
    velocity = joints.velocity
    if use_measured_velocity and velocity is None:
        raise SignalError(
            "use_measured_velocity was asked but joint_states carry no velocity; "
            "differentiate the positions instead (use_measured_velocity=False)"
        )

    imu = recording.imu
    gyro = accel = None
    if imu is not None:
        t_imu = np.asarray(imu.t_ns, dtype=np.int64)
        _imu_rate(imu)
        check_finite(np.asarray(imu.angular_velocity), "imu angular_velocity")
        check_finite(np.asarray(imu.linear_acceleration), "imu linear_acceleration")
        keep = (t_ns >= t_imu[0]) & (t_ns <= t_imu[-1])
        if keep.sum() < 2:
            raise SignalError(
                f"the IMU ({t_imu[0]}..{t_imu[-1]} ns) and joint_states ({t_ns[0]}..{t_ns[-1]} "
                "ns) do not overlap; check the stamps of both streams"
            )
        if not keep.all():
            warnings.append(
                f"{int((~keep).sum())} joint sample(s) outside the IMU's time span dropped"
            )
            t_ns, q, tau = t_ns[keep], q[keep], tau[keep]
            velocity = None if velocity is None else velocity[keep]
        gyro = resample(t_imu, imu.angular_velocity, t_ns)
        accel = resample(t_imu, imu.linear_acceleration, t_ns)

    check_finite(q, "joint positions")
    check_finite(tau, "joint torques")
    if velocity is not None and (use_measured_velocity or velocity_convention != "instantaneous"):
        check_finite(np.asarray(velocity), "joint velocities")

    names = tuple(joints.names)
    if settings is None:
        settings, per_joint, imu_settings = choose_filters(
            q, rate, _imu_input(imu), kind, warnings, cutoffs or {}, names,
            _columns(joint_groups, names))
    else:
        per_joint = tuple(joint_settings) if joint_settings else (settings,) * len(names)
        if len(per_joint) != len(names):
            raise SignalError(f"joint_settings has {len(per_joint)} filters for {len(names)} "
                              "joints; give one per joint")
        if imu is not None and imu_settings is None:
            # An explicit joint filter does not replace the IMU's own (a gyro is far noisier).
            imu_cutoff = {"imu": cutoffs["imu"]} if cutoffs and "imu" in cutoffs else {}
            _, _, imu_settings = choose_filters(q, rate, _imu_input(imu), kind, warnings,
                                                imu_cutoff, names)
        elif imu is None:
            imu_settings = None
    # The joint filter sets the trim. The IMU filter can be far longer (a body at rest has no
    # gyro band, so its window is as long as the log allows); its edge samples come from the
    # polynomials fitted to the first and last windows (Savitzky–Golay) or the smoother's own
    # edges, which is accurate for the slow signals such a long window is chosen for, so the
    # IMU does not make the analysis lose the ends of the log.
    n_trim = max(f.trim_samples(rate) for f in (settings, *per_joint))
    if trim_s is not None:
        n_trim = math.ceil(trim_s * rate)
    n = t_ns.shape[0]
    if 2 * n_trim >= n:
        raise SignalError(
            f"trimming {n_trim} samples at each edge leaves nothing of {n} samples; use a "
            "longer recording, a shorter filter or a smaller trim_s"
        )

    if velocity_convention not in VELOCITY_CONVENTIONS:
        raise SignalError(
            f"unknown velocity convention {velocity_convention!r}: expected "
            f"{VELOCITY_INSTANTANEOUS!r} or {VELOCITY_BACKWARD_DIFFERENCE!r}"
        )
    backward = velocity_convention == VELOCITY_BACKWARD_DIFFERENCE
    qd = differentiate_columns(q, rate, per_joint)
    if backward:
        # q̈ at the stamp is the forward difference of backward-difference velocities.
        ddq = qd.second
        dq = (
            smooth_columns(np.asarray(velocity, dtype=np.float64), rate, per_joint)
            if velocity is not None else _half_sample_earlier(qd.first)
        )
    elif use_measured_velocity:
        assert velocity is not None
        vd = differentiate_columns(np.asarray(velocity, dtype=np.float64), rate, per_joint)
        dq, ddq = vd.value, vd.first
    else:
        dq, ddq = qd.first, qd.second
    tau_f = smooth_columns(tau, rate, per_joint)
    omega = omega_dot = force = None
    if gyro is not None and accel is not None and imu_settings is not None:
        wd = differentiate(gyro, rate, imu_settings)
        omega, omega_dot = wd.value, wd.first
        if backward:
            omega_dot = _half_sample_later(omega_dot)
        force = smooth(accel, rate, imu_settings)

    rows = slice(n_trim, n - n_trim, decimate)
    new_rate = rate / decimate
    if decimate > 1 and settings.cutoff_hz(rate) > 0.5 * new_rate:
        warnings.append(
            f"filter cutoff {settings.cutoff_hz(rate):.1f} Hz is above the Nyquist frequency "
            f"{0.5 * new_rate:.1f} Hz after decimating by {decimate}: content may alias"
        )

    def cut(x: FloatArray | None) -> FloatArray | None:
        return None if x is None else np.ascontiguousarray(x[rows])

    t_out = t_ns[rows]
    t0 = int(recording.joints.t_ns[0])
    return ConditionedSignals(
        t_ns=t_out,
        t_s=(t_out - t0).astype(np.float64) * 1e-9,
        rate_hz=new_rate,
        joint_names=tuple(joints.names),
        q=np.ascontiguousarray(qd.value[rows]),
        dq=np.ascontiguousarray(dq[rows]),
        ddq=np.ascontiguousarray(ddq[rows]),
        tau=np.ascontiguousarray(tau_f[rows]),
        omega=cut(omega),
        omega_dot=cut(omega_dot),
        specific_force=cut(force),
        imu_frame_id=None if imu is None else imu.frame_id,
        settings=settings,
        imu_settings=imu_settings,
        warnings=tuple(warnings),
        joint_settings=() if all(f == settings for f in per_joint) else per_joint,
    )
