"""The filter settings types: one per filter, behind the :class:`~legid.signals.filter.Filter`
protocol.

``FilterSettings`` is either :class:`~legid.signals.savgol.SavgolSettings` or
:class:`~legid.signals.kalman.KalmanSettings`; :data:`FILTER_TYPES` maps a kind to its type.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from legid.errors import SignalError
from legid.signals.filter import Derivatives, Filter, FilterKind, FloatArray
from legid.signals.kalman import KalmanModel, KalmanSettings
from legid.signals.savgol import SavgolSettings

FilterSettings = SavgolSettings | KalmanSettings
#: Every filter kind and its settings type.
FILTER_TYPES: Mapping[FilterKind, type[SavgolSettings] | type[KalmanSettings]] = {
    "savgol": SavgolSettings,
    "kalman": KalmanSettings,
}
FILTER_KINDS: tuple[FilterKind, ...] = tuple(FILTER_TYPES)


def settings_from_dict(values: Mapping[str, Any]) -> FilterSettings:
    """Settings from their :meth:`to_dict` form (``"method"`` names the kind).

    Raises:
        SignalError: an unknown kind or fields the kind does not have.
    """
    fields = dict(values)
    kind = fields.pop("method", None)
    if kind == "savgol":
        try:
            return SavgolSettings(**fields)
        except TypeError as err:
            raise SignalError(f"Savitzky–Golay settings {values!r}: {err}") from err
    if kind == "kalman":
        try:
            return KalmanSettings(**fields)
        except TypeError as err:
            raise SignalError(f"Kalman settings {values!r}: {err}") from err
    raise SignalError(f"filter method must be one of {', '.join(FILTER_KINDS)}, got {kind!r}")


__all__ = [
    "FILTER_KINDS",
    "FILTER_TYPES",
    "Derivatives",
    "Filter",
    "FilterKind",
    "FilterSettings",
    "FloatArray",
    "KalmanModel",
    "KalmanSettings",
    "SavgolSettings",
    "settings_from_dict",
]
