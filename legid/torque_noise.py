"""The torque sensors' noise after the torques' filter: the floor of the held-out error.

White noise of standard deviation σ [N·m] on a joint's measured torque leaves σ·‖h‖ after that
joint's filter (h: the filter's impulse response, ``legid.signals.choice``). The held-out
prediction error of any parameters, the true ones included, is at least that on average: on a
joint whose torque is small against its sensor's noise (a light knee, a wheel) no identification
and no longer log predicts the filtered measurement better. σ comes from the raw torques' 4th
differences (``legid.signals.bandwidth.estimate_noise_std``), so a log says its own floor.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from legid.recording import Recording
from legid.signals import ConditionedSignals, FilterSettings, smooth
from legid.signals.bandwidth import MIN_SAMPLES, estimate_noise_std

FloatArray = NDArray[np.float64]

#: How many standard deviations of its own sampling spread the realized noise RMS on the
#: held-out rows may exceed the floor's expectation by and still count as the floor.
FLOOR_SIGMAS = 3.0
_IMPULSE_SAMPLES = 8001


@functools.lru_cache(maxsize=64)
def _impulse_response(settings: FilterSettings, rate_hz: float) -> FloatArray:
    n = max(_IMPULSE_SAMPLES, 4 * settings.min_samples(rate_hz) + 1)
    e = np.zeros(n)
    e[n // 2] = 1.0
    return np.asarray(smooth(e, rate_hz, settings), dtype=np.float64)


def smoothing_gain(settings: FilterSettings, rate_hz: float) -> float:
    """‖h‖: the RMS a filter leaves of unit-variance white noise (its impulse response's norm)."""
    return float(np.linalg.norm(_impulse_response(settings, rate_hz)))


def correlation_samples(settings: FilterSettings, rate_hz: float) -> float:
    """L = Σ_k ρ(k)² [samples], ρ the autocorrelation of the filtered white noise: the mean
    square of n filtered noise samples spreads by √(2L/n) of its expectation."""
    h = _impulse_response(settings, rate_hz)
    autocorrelation = np.correlate(h, h, mode="full")
    return float(np.sum(autocorrelation**2) / np.sum(h**2) ** 2)


def at_noise_floor(error: float, torque_rms: float, floor: float, samples: int,
                   settings: FilterSettings, rate_hz: float, poor_fraction: float) -> bool:
    """Whether a held-out error [N·m] is what the sensor noise leaves: its power beyond the
    floor's (up to :data:`FLOOR_SIGMAS` of the floor's own spread over ``samples`` rows) is
    within ``poor_fraction`` of the joint's torque RMS."""
    spread = FLOOR_SIGMAS * np.sqrt(2.0 * correlation_samples(settings, rate_hz)
                                    / max(samples, 1))
    return bool(error**2 <= floor**2 * (1.0 + spread) + (poor_fraction * torque_rms) ** 2)


def torque_noise_floor(recording: Recording, signals: ConditionedSignals) -> tuple[float, ...]:
    """(J,) expected RMS [N·m] of each joint's torque-sensor noise after its filter, in
    ``signals.joint_names`` order (``signals``: ``recording`` conditioned); empty when the log
    has no measured torques (commanded torques carry no sensor noise).
    """
    joints = recording.joints
    if joints.effort is None:
        return ()
    columns = [list(joints.names).index(name) for name in signals.joint_names]
    effort = np.asarray(joints.effort, dtype=np.float64)[:, columns]
    effort = effort[np.isfinite(effort).all(axis=1)]  # rows the conditioning left out, if any
    if effort.shape[0] < MIN_SAMPLES:
        return ()
    sigma = estimate_noise_std(effort)
    return tuple(float(sigma[c]) * smoothing_gain(signals.joint_filter(c), signals.rate_hz)
                 for c in range(len(signals.joint_names)))


def floor_warning(at_floor: Mapping[str, Sequence[str]], joints: Sequence[str],
                  torque_rms: FloatArray, floor: FloatArray) -> str:
    """The warning for the joints whose held-out error is at their noise floor.

    Args:
        at_floor: joint -> the methods' errors there (e.g. ``["direct 23%"]``).
        joints: the limb's joints; torque_rms, floor: (n,) [N·m] in that order.
    """
    rms = dict(zip(joints, torque_rms, strict=True))
    noise = dict(zip(joints, floor, strict=True))
    parts = [f"{joint} ({', '.join(said)}; the filtered sensor noise alone "
             f"{100 * noise[joint] / rms[joint]:.0f}%)" for joint, said in at_floor.items()]
    return (
        f"held-out torque error at the torque sensors' noise floor on {'; '.join(parts)} of "
        "the joint's torque RMS: the joint's torque is small against its sensor's noise, which "
        "no parameters predict; a longer log does not lower this floor, larger torques (a "
        "faster excitation) or a quieter sensor do"
    )


__all__ = ["FLOOR_SIGMAS", "at_noise_floor", "correlation_samples", "floor_warning",
           "smoothing_gain", "torque_noise_floor"]
