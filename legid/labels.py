"""What a person reads about a result: parameter units, numbers with the digits that show them,
and how the body's motion entered the limb equations.

Shared by the terminal tables (``legid.terminal``), the Markdown summary and the report, so that
they say the same thing in the same way.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from legid.analysis import Setup
    from legid.base_parameters import BaseParameters

#: Unit of a standard parameter, by its name's suffix (``"LF_THIGH.mc_x"`` -> ``mc``), for
#: revolute joints (a legged robot's): inertia about the joint frame, friction per joint.
UNITS: dict[str, str] = {
    "m": "kg", "mc": "kg·m", "I": "kg·m²",
    "fv": "N·m·s/rad", "fc": "N·m", "fo": "N·m", "ia": "kg·m²",
}


def parameter_unit(name: str) -> str:
    """The unit of the standard parameter ``name`` (``"LF_KFE.fv"`` -> ``"N·m·s/rad"``);
    ``""`` for a name of no known kind."""
    suffix = name.rsplit(".", 1)[-1]
    return UNITS.get(suffix.split("_", 1)[0], "")


def base_units(base: BaseParameters) -> tuple[str, ...]:
    """(n_b,) the unit of each base parameter: its leading standard parameter's (every term of a
    base parameter has that unit, the coefficients carrying lengths)."""
    return tuple(parameter_unit(base.standard_names[int(j)]) for j in base.independent)


def significant(value: float | None, digits: int = 4) -> str:
    """``value`` with ``digits`` significant digits, trailing zeros kept (``0.99999`` ->
    ``"1.000"``), scientific below 1e-4 and from 10^digits (``1e-5`` -> ``"1.0e-05"`` with 2
    digits); ``"-"`` for None or not finite."""
    if value is None or not math.isfinite(value):
        return "-"
    if value == 0:
        return "0"
    return format(value, f"#.{max(digits, 1)}g").rstrip(".")


def percent(value: float | None, digits: int = 2) -> str:
    """A percentage with ``digits`` significant digits (``0.00025`` -> ``"2.5e-04%"``)."""
    text = significant(value, digits)
    return text if text == "-" else f"{text}%"


def decoupling(setup: Setup) -> str:
    """How the body's motion entered the limb equations, as the analysis used it: ``"IMU"``,
    ``"IMU, rotation ignored"``, the IMU's whole-log mean for a still body
    (``legid.still_body``) or ``"none (...: body assumed fixed and upright)"`` — the latter
    also for a log without an IMU, whatever was asked."""
    if setup.motion.still:
        x, y, z = (float(v) for v in setup.motion.up_in_imu)
        norm = math.sqrt(x * x + y * y + z * z)
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, z / norm)))) if norm else 0.0
        return (f"IMU mean (body still: ω = 0, gravity {norm:.4g} m/s² from the whole log's "
                f"specific force, {tilt:.2f}° from the IMU's z)")
    if not setup.motion.from_imu:
        why = "IMU ignored" if setup.log.has_imu else "the log has no IMU"
        return f"none ({why}: body assumed fixed and upright)"
    return "IMU" if setup.options.rotation else "IMU, rotation ignored"


__all__ = ["UNITS", "base_units", "decoupling", "parameter_unit", "percent", "significant"]
