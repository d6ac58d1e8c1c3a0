"""The filters of a log's signals: each joint's own, the torques', the IMU's.

The bandwidth rule (``legid.signals.bandwidth``) applied per limb: the q, q̇, q̈ and τ of a
limb's joints share the filter of the widest q̈ band of those joints and of the gyro's ω̇, so
that one fast joint (a wheel) does not give every limb a short, noisy window and slow limbs keep
a long one, while every term of a limb's equations passes the same filter (parallel filtering:
a joint's torque holds the accelerations of the limb's other joints; giving each joint its own
band put ideal paper16 estimates 100 % off). The IMU gets the gyro's band. A cutoff given by
hand (``cutoffs``) replaces the rule's choice. See ``docs/signals.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from legid.signals.bandwidth import estimate_bandwidth, estimate_noise_std, settings_for_bandwidth
from legid.signals.differentiation import differentiate, smooth
from legid.signals.settings import (
    FILTER_TYPES,
    Derivatives,
    FilterKind,
    FilterSettings,
    FloatArray,
)


def choose_filters(
    q: FloatArray,
    rate_hz: float,
    gyro: tuple[FloatArray, float] | None,
    kind: FilterKind,
    warnings: list[str],
    cutoffs: Mapping[str, float],
    names: tuple[str, ...],
    groups: Sequence[Sequence[int]] | None = None,
) -> tuple[FilterSettings, tuple[FilterSettings, ...], FilterSettings | None]:
    """The widest joint filter, each joint's filter and the IMU filter, by the bandwidth rule
    (see the module docstring); ``cutoffs`` [Hz] replace the rule's choice.

    Args:
        q: (N, J) joint positions [rad] on the joint clock of ``rate_hz`` [Hz].
        gyro: the gyro (M, 3) [rad/s] and its own rate [Hz], or None without IMU.
        names: the J joint names (the keys of ``cutoffs``).
        cutoffs: ``"joints"``: every joint's; a joint's name: its group's (the largest of its
            group's when several are given); ``"imu"``: the IMU's.
        groups: columns of the joints that share one filter (a limb's); the joints of no group
            share the widest band of all joints. None: one group of every joint.
    """
    sigma = estimate_noise_std(q)
    q_band = estimate_bandwidth(q, rate_hz, deriv=2, noise_std=sigma)
    gyro_band = np.full(1, np.nan)
    gyro_sigma = 1.0
    if gyro is not None:
        gyro_sigma = float(np.median(estimate_noise_std(gyro[0])))
        gyro_band = estimate_bandwidth(gyro[0], gyro[1], deriv=1)
    duration = q.shape[0] / rate_hz

    def top(band: FloatArray) -> float:
        return float(np.nanmax(band)) if np.isfinite(band).any() else 0.0

    def given(cutoff: float, noise: float) -> FilterSettings:
        settings_type = FILTER_TYPES[kind]
        return settings_type.for_cutoff(cutoff, rate_hz, noise_std=noise,
                                        bandwidth_hz=cutoff / settings_type.cutoff_factor)

    def rule(band: float, noise: float) -> FilterSettings:
        return settings_for_bandwidth(band, rate_hz, kind=kind, noise_std=noise,
                                      duration_s=duration)

    noise = float(np.median(sigma))
    widest_band = max(top(q_band), top(gyro_band))
    if widest_band == 0.0 and not cutoffs:
        warnings.append(
            "no joint or gyro motion stands out of the noise floor; filtering with the "
            "lowest cutoff the recording resolves (is the robot excited?)"
        )
    everyone = list(range(len(names)))
    grouped = [list(g) for g in (groups if groups is not None else [everyone]) if len(g)]
    seen = {c for g in grouped for c in g}
    rest = [c for c in everyone if c not in seen]
    if rest:
        grouped.append(rest)
    per_joint: list[FilterSettings | None] = [None] * len(names)
    for group in grouped:
        chosen = [cutoffs[names[c]] for c in group if names[c] in cutoffs]
        if "joints" in cutoffs:
            settings = given(cutoffs["joints"], noise)
        elif chosen:
            settings = given(max(chosen), noise)
        else:
            # The torques of a limb hold every joint's acceleration and the body's (ω̇).
            settings = rule(max(top(q_band[group]), top(gyro_band)), noise)
        for c in group:
            per_joint[c] = settings
    joints = tuple(f for f in per_joint if f is not None)
    widest = (given(cutoffs["joints"], noise) if "joints" in cutoffs
              else rule(widest_band, noise))
    if joints and max(f.cutoff_hz(rate_hz) for f in joints) > widest.cutoff_hz(rate_hz):
        widest = max(joints, key=lambda f: f.cutoff_hz(rate_hz))
    if gyro is None:
        return widest, joints, None
    imu = (given(cutoffs["imu"], gyro_sigma) if "imu" in cutoffs
           else rule(top(gyro_band), gyro_sigma))
    return widest, joints, imu


def differentiate_columns(x: FloatArray, rate_hz: float,
                           per_column: tuple[FilterSettings, ...]) -> Derivatives:
    """q, q̇, q̈ of every column of ``x`` (N, J) with its own filter."""
    value, first, second = (np.empty_like(x) for _ in range(3))
    groups: dict[FilterSettings, list[int]] = {}
    for c, settings in enumerate(per_column):
        groups.setdefault(settings, []).append(c)
    for settings, columns in groups.items():
        d = differentiate(x[:, columns], rate_hz, settings)
        value[:, columns], first[:, columns], second[:, columns] = d.value, d.first, d.second
    return Derivatives(value=value, first=first, second=second)


def smooth_columns(x: FloatArray, rate_hz: float,
                    per_column: tuple[FilterSettings, ...]) -> FloatArray:
    """Every column of ``x`` (N, J) smoothed with its own filter (the value only: a
    Savitzky–Golay filter then computes one array of three)."""
    value = np.empty_like(x)
    groups: dict[FilterSettings, list[int]] = {}
    for c, settings in enumerate(per_column):
        groups.setdefault(settings, []).append(c)
    for settings, columns in groups.items():
        value[:, columns] = smooth(x[:, columns], rate_hz, settings)
    return value


__all__ = ["choose_filters", "differentiate_columns", "smooth_columns"]
