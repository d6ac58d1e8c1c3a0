"""Signal conditioning: resampling, and zero-phase filtering and differentiation.

Two interchangeable filters behind one interface (:class:`FilterSettings`): Savitzky–Golay
(:mod:`legid.signals.savgol`) and a Kalman/RTS smoother on constant-acceleration or
constant-jerk models (:mod:`legid.signals.kalman`, the only module that imports filterpy).
:func:`choose_settings` picks either from the signal's bandwidth
(:mod:`legid.signals.bandwidth`); :func:`condition` turns a whole
:class:`~legid.recording.Recording` into :class:`ConditionedSignals` with the same filter on
every stream. See ``docs/signals.md``.
"""

from legid.signals import kalman, savgol
from legid.signals.bandwidth import (
    choose_settings,
    estimate_bandwidth,
    estimate_noise_std,
    settings_for_bandwidth,
)
from legid.signals.conditioning import ConditionedSignals, condition
from legid.signals.differentiation import differentiate, smooth
from legid.signals.resample import resample
from legid.signals.settings import Derivatives, FilterSettings

__all__ = [
    "ConditionedSignals",
    "Derivatives",
    "FilterSettings",
    "choose_settings",
    "condition",
    "differentiate",
    "estimate_bandwidth",
    "estimate_noise_std",
    "kalman",
    "resample",
    "savgol",
    "settings_for_bandwidth",
    "smooth",
]
