"""The trot's gait: timing and size (derived from the leg length unless overridden), the
diagonal-pair schedule and the per-leg load weights. The controller is
``recorder.trot_control``.

Defaults scale with the mean leg length L (``recorder.stance``) by dynamic similarity (equal
Froude number v²/(g L) across robots), calibrated so that paper16 keeps its tuned gait:
period ``1.65 √(L/g)``, step height ``0.07 L``, forward speed ``0.085 √(g L)``.

Schedule: legs are paired on the diagonals (front-left with hind-right, ...): pair A has phase
offset 0, pair B ½. Each leg is in stance for ``duty`` of the cycle, in swing for the rest, so
with ``duty > ½`` all four feet touch the ground around each exchange. The robot first stands
(``stand_s``), then the gait and the forward speed are ramped in over ``ramp_s`` with a raised
cosine.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from legid.errors import UsageError
from legid.schema import STANDARD_GRAVITY

PERIOD_PER_SQRT_L_G = 1.65  # period / √(L/g)
STEP_HEIGHT_PER_L = 0.07
SPEED_PER_SQRT_G_L = 0.085  # Froude-scaled forward speed v / √(g L)
_WEIGHT_BLEND = 0.15  # share of a stance phase over which a leg takes or gives its load
_GRAVITY = STANDARD_GRAVITY  # [m/s²] for the similarity scaling of the defaults


@dataclass(frozen=True)
class TrotParameters:
    """The trot's timing and size; None: derived from the leg length (see the module).

    Attributes:
        period_s: gait cycle [s]. duty: share of the cycle a foot is on the ground (½ < duty < 1).
        step_height_m: swing lift [m]. speed_m_s: commanded forward speed [m/s].
        stand_s: standing time before the gait starts [s]. ramp_s: ramp of lift and speed [s].
        height_fraction: first standing depth tried, as a share of the leg length (lowered
            until inverse kinematics reaches it inside the joint limits).
        raibert_gain: touchdown correction per velocity error [s].
        foot_friction: Coulomb friction coefficient of foot and ground [-].
    """

    period_s: float | None = None
    duty: float = 0.6
    step_height_m: float | None = None
    speed_m_s: float | None = None
    stand_s: float = 1.0
    ramp_s: float = 1.5
    height_fraction: float = 0.75
    raibert_gain: float = 0.05
    foot_friction: float = 1.0

    def validate(self) -> None:
        """Raise :class:`UsageError` for a gait that cannot work."""
        if not 0.5 < self.duty < 1.0:
            raise UsageError(f"trot duty must be in (0.5, 1), got {self.duty}")
        sizes = (self.period_s, self.step_height_m, self.stand_s, self.ramp_s)
        if any(v is not None and not (np.isfinite(v) and v >= 0) for v in sizes) or (
            self.period_s is not None and self.period_s <= 0
        ):
            raise UsageError(
                f"trot period, step height, stand and ramp times must be finite and positive; "
                f"got {self.period_s} s, {self.step_height_m} m, {self.stand_s} s, "
                f"{self.ramp_s} s"
            )
        if self.speed_m_s is not None and not np.isfinite(self.speed_m_s):
            raise UsageError(f"trot speed must be finite, got {self.speed_m_s}")
        if not 0.3 < self.height_fraction < 1.0:
            raise UsageError(f"standing height fraction must be in (0.3, 1), got "
                             f"{self.height_fraction}")

    @property
    def stance_s(self) -> float:
        """Stance time of one leg [s] (after :func:`derive_gait`)."""
        return float(self.period_s or 0.0) * self.duty

    def describe(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def derive_gait(parameters: TrotParameters, leg_length: float) -> TrotParameters:
    """``parameters`` with every None field scaled to a leg of length ``leg_length`` [m]."""
    root = float(np.sqrt(leg_length / _GRAVITY))
    return replace(
        parameters,
        period_s=parameters.period_s or PERIOD_PER_SQRT_L_G * root,
        step_height_m=(STEP_HEIGHT_PER_L * leg_length if parameters.step_height_m is None
                       else parameters.step_height_m),
        speed_m_s=(SPEED_PER_SQRT_G_L * _GRAVITY * root if parameters.speed_m_s is None
                   else parameters.speed_m_s),
    )


class GaitSchedule:
    """Phase, stance/swing and load weight of each leg over time.

    Args:
        parameters: a derived gait (no None fields).
        pair_a: per leg, True for the diagonal pair that starts in stance (phase offset 0).
    """

    def __init__(self, parameters: TrotParameters, pair_a: Sequence[bool]) -> None:
        self.params = parameters
        self.offsets = [0.0 if a else 0.5 for a in pair_a]

    def state(self, t: float) -> tuple[float, float, list[float]]:
        """(gait amplitude in [0, 1], commanded distance travelled [m], per-leg phase or −1
        while standing) at time t [s]."""
        p = self.params
        moving = t - p.stand_s
        if moving <= 0.0:
            return 0.0, 0.0, [-1.0] * len(self.offsets)
        speed = float(p.speed_m_s or 0.0)
        if moving >= p.ramp_s or p.ramp_s == 0:
            amplitude = 1.0
            distance = speed * (moving - 0.5 * p.ramp_s)
        else:
            x = np.pi * moving / p.ramp_s
            amplitude = float(0.5 * (1.0 - np.cos(x)))
            distance = speed * 0.5 * (moving - p.ramp_s / np.pi * np.sin(x))
        clock = moving / float(p.period_s or 1.0)
        return amplitude, float(distance), [(clock + o) % 1.0 for o in self.offsets]

    def load(self, phase: float, amplitude: float) -> float:
        """Load weight in [0, 1] of a leg at ``phase`` (−1: standing)."""
        if phase < 0.0:
            return 1.0
        duty = self.params.duty
        if phase >= duty:
            return 0.0
        s = phase / duty
        weight = min(1.0, s / _WEIGHT_BLEND, (1.0 - s) / _WEIGHT_BLEND)
        return float(max(weight, 1.0 - amplitude))

    def swing(self, phase: float, amplitude: float) -> tuple[bool, float]:
        """(in swing, swing progress in [0, 1)) of a leg at ``phase``."""
        duty = self.params.duty
        if phase < duty or amplitude == 0.0:
            return False, 0.0
        return True, (phase - duty) / (1.0 - duty)


def parse_stand_pose(text: str, names: Sequence[str]) -> dict[str, float]:
    """``"KEY=rad;..."`` (joint names or name suffixes such as ``KFE``) -> joint name -> [rad]."""
    values: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in text.split(";"))):
        key, sep, value = item.partition("=")
        try:
            angle = float(value)
        except ValueError as err:
            raise UsageError(f"--stand-pose item {item!r}: expected KEY=radians") from err
        if not sep:
            raise UsageError(f"--stand-pose item {item!r}: expected KEY=radians")
        matched = [n for n in names if n == key or n.endswith(key)]
        if not matched:
            raise UsageError(f"--stand-pose key {key!r} matches no joint; joints: {list(names)}")
        for name in matched:
            values[name] = angle
    return values


__all__ = ["GaitSchedule", "TrotParameters", "derive_gait", "parse_stand_pose"]
