"""Entity paths of the ``.rrd``: one function per kind of data, shared by the writer, the
blueprint and the tests (see ``docs/diagnostics.md`` for the tree)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from legid.errors import OutputError, UsageError


def default_rrd_path(
    log: str | os.PathLike[str], json_out: str | os.PathLike[str] | None = None
) -> Path:
    """Where ``--rrd`` writes by default: beside the JSON output (``OUT.json`` -> ``OUT.rrd``),
    else ``<log name>.rrd`` in the current folder."""
    if json_out is not None:
        return Path(json_out).with_suffix(".rrd")
    return Path(Path(log).name).with_suffix(".rrd")


def check_rrd_target(path: str | os.PathLike[str], *, force: bool) -> Path:
    """The ``.rrd`` path, or a :class:`UsageError` when it exists (without ``force``) or is a
    folder."""
    target = Path(path)
    if target.exists() and not force:
        raise OutputError(f"{target} exists: choose another `rrd` path or overwrite it (`force`)",
                          target=str(target), exists=True)
    if target.is_dir():
        raise UsageError(f"{target} is a folder: give the path of a .rrd file")
    return target


#: Joint quantities logged per joint, and the variants of each.
QUANTITIES: tuple[str, ...] = ("q", "dq", "ddq")
VARIANTS: tuple[str, ...] = ("raw", "filtered")

ROBOT = "robot"
SUMMARY = "summary"
EVENTS = "events"
IMU = "imu"


def joint_signals(limb: str, quantity: str) -> str:
    """``joints/<limb>/<q|dq|ddq>``: (N, 2n) series, the raw then the filtered series of each
    joint of the limb (``"<joint> raw"``, ``"<joint>"``) [rad, rad/s, rad/s²]; when the
    conditioned clock is not the raw one (resampled), the parent of :func:`joint_signal`'s
    two entities."""
    return f"joints/{limb}/{quantity}"


def joint_signal(limb: str, quantity: str, variant: str) -> str:
    """``joints/<limb>/<q|dq|ddq>/<raw|filtered>``: (N, n) series, one per joint of the limb,
    logged so only for a resampled joint clock (else :func:`joint_signals`)."""
    return f"joints/{limb}/{quantity}/{variant}"


def torques(limb: str, joint: str) -> str:
    """``torques/<limb>/<joint>``: (N, 1 + 2S) series: the measured torque, the S
    predictions (methods, then ``truth``), then the S residuals measured − prediction, in the
    same order [N·m]. The joint's torque view and residual view each show and name their part
    (:func:`fit_names`)."""
    return f"torques/{limb}/{joint}"


def fit_names(series: Sequence[str], part: str) -> list[str]:
    """Names of a :func:`torques` entity's 1 + 2S series in its ``"torque"`` or
    ``"residual"`` view, in column order (``""``: not drawn there)."""
    hidden = [""] * len(series)
    if part == "torque":
        return ["measured", *series, *hidden]
    if part == "residual":
        return ["", *hidden, *series]
    raise ValueError(f"part must be 'torque' or 'residual', got {part!r}")


def parameter_table(limb: str) -> str:
    """``parameters/<limb>/table``: the base-parameter table (Markdown)."""
    return f"parameters/{limb}/table"


VALIDATION = "validation"


def holdout_rms(method: str) -> str:
    """``validation/<method>``: held-out torque RMS of every analyzed joint, limb after limb
    [N·m] (bar chart; the methods side by side)."""
    return f"{VALIDATION}/{method}"


def imu_signals(signal: str) -> str:
    """``imu/<angular_velocity|specific_force>``: (N, 6) series, raw x, y, z then filtered
    x, y, z, when the conditioned clock is the IMU's own (else the parent of :func:`imu`'s
    two entities)."""
    return f"imu/{signal}"


def imu(signal: str, variant: str) -> str:
    """``imu/<angular_velocity|angular_acceleration|specific_force>/<raw|filtered>`` (N, 3)."""
    return f"imu/{signal}/{variant}"


def contact(foot: str, variant: str) -> str:
    """``contacts/<foot>/<true|estimated>``: contact force (N, 3) [N]."""
    return f"contacts/{foot}/{variant}"


def joint_transform(joint: str) -> str:
    """``robot/joint_transforms/<joint>``: the animated parent_from_child transform."""
    return f"{ROBOT}/joint_transforms/{joint}"


def skeleton(joint: str) -> str:
    """``robot/skeleton/<joint>``: segment from the parent link's origin to the joint."""
    return f"{ROBOT}/skeleton/{joint}"


def base_pose() -> str:
    """``robot/base_pose``: world_from_base when the log carries the body's pose."""
    return f"{ROBOT}/base_pose"
