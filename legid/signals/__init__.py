"""Signal conditioning: resampling, and zero-phase filtering and differentiation.

Two interchangeable filters behind one protocol (:class:`Filter`): Savitzky–Golay
(:class:`SavgolSettings`, :mod:`legid.signals.savgol`) and a Kalman/RTS smoother on
constant-acceleration or constant-jerk models (:class:`KalmanSettings`,
:mod:`legid.signals.kalman`, the only module that imports filterpy); ``FilterSettings`` is
either.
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
from legid.signals.settings import (
    FILTER_KINDS,
    FILTER_TYPES,
    Derivatives,
    Filter,
    FilterKind,
    FilterSettings,
    KalmanSettings,
    SavgolSettings,
    settings_from_dict,
)

__all__ = [
    "FILTER_KINDS",
    "FILTER_TYPES",
    "ConditionedSignals",
    "Derivatives",
    "Filter",
    "FilterKind",
    "FilterSettings",
    "KalmanSettings",
    "SavgolSettings",
    "choose_settings",
    "condition",
    "differentiate",
    "estimate_bandwidth",
    "estimate_noise_std",
    "kalman",
    "resample",
    "savgol",
    "settings_for_bandwidth",
    "settings_from_dict",
    "smooth",
]
