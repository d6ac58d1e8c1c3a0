"""Time series of the ``.rrd``, each logged whole with ``send_columns`` on the ``time`` timeline
(seconds since the log's first joint stamp).

- joints: raw q (encoder), raw q̇ (the log's velocity, or a finite difference of q when it has
  none), raw q̈ (finite difference of the raw q̇: what differentiation without a filter gives),
  and the filtered q, q̇, q̈ the identification used;
- torques: the filtered measured torque, every method's prediction and the truth's, and the
  residuals (Figs. 3–4);
- IMU: raw and filtered gyro and specific force, filtered angular acceleration;
- contacts: the simulator's true contact forces where the log has them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from legid.diagnostics import paths
from legid.diagnostics.decimation import display_rows
from legid.diagnostics.style import (
    AXIS_COLORS,
    JOINT_COLORS,
    LINE_WIDTH,
    MEASURED_COLOR,
    MEASURED_WIDTH,
    RAW_AXIS_COLORS,
    RAW_COLOR,
    RAW_WIDTH,
    rgb,
)
from legid.predictions import LimbPredictions, series_color
from legid.recording import Recording
from legid.signals import ConditionedSignals

if TYPE_CHECKING:
    from legid.contact_forces import FootForces

FloatArray = NDArray[np.float64]

def _send(
    rec: rr.RecordingStream,
    entity: str,
    t_s: FloatArray,
    values: FloatArray,
    names: str | Sequence[str],
    colors: str | Sequence[str],
    full_rate: bool,
    widths: Sequence[float] | None = None,
) -> None:
    """One entity of 1 or k series: static style, then the (N,) or (N, k) column (decimated
    for display unless ``full_rate``, :mod:`legid.diagnostics.decimation`)."""
    names_ = [names] if isinstance(names, str) else list(names)
    colors_ = [colors] if isinstance(colors, str) else list(colors)
    rec.log(entity, rr.SeriesLines(names=names_, colors=[rgb(c) for c in colors_],
                                   widths=list(widths) if widths is not None else None),
            static=True)
    rows = display_rows(t_s, full_rate=full_rate)
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn("time", duration=np.asarray(t_s)[rows])],
        columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)[rows]),
    )


def _finite_difference(t_s: FloatArray, x: FloatArray) -> FloatArray:
    if t_s.shape[0] < 2:
        return np.zeros_like(x)
    return np.asarray(np.gradient(x, t_s, axis=0))


def log_joint_signals(
    rec: rr.RecordingStream,
    recording: Recording,
    sig: ConditionedSignals,
    limbs: Mapping[str, Sequence[str]],
    full_rate: bool = False,
) -> None:
    """Raw (faded grey) and filtered q [rad], q̇ [rad/s], q̈ [rad/s²] of the joints of every
    limb (limb name -> its joint names)."""
    raw = recording.joints
    t_raw = (raw.t_ns - raw.t_ns[0]) * 1e-9
    q_raw = np.asarray(raw.position, dtype=np.float64)
    dq_raw = (np.asarray(raw.velocity, dtype=np.float64) if raw.velocity is not None
              else _finite_difference(t_raw, q_raw))
    ddq_raw = _finite_difference(t_raw, dq_raw)
    raw_of = {"q": q_raw, "dq": dq_raw, "ddq": ddq_raw}
    filtered_of = {"q": sig.q, "dq": sig.dq, "ddq": sig.ddq}
    for limb_name, limb_joints in limbs.items():
        joints = list(limb_joints)
        i_raw = [raw.names.index(j) for j in joints]
        i_sig = [sig.joint_names.index(j) for j in joints]
        for quantity in paths.QUANTITIES:
            _send(rec, paths.joint_signal(limb_name, quantity, "raw"), t_raw,
                  raw_of[quantity][:, i_raw], [f"{j} raw" for j in joints],
                  [RAW_COLOR] * len(joints), full_rate, [RAW_WIDTH] * len(joints))
            _send(rec, paths.joint_signal(limb_name, quantity, "filtered"), sig.t_s,
                  filtered_of[quantity][:, i_sig], joints, JOINT_COLORS[: len(joints)],
                  full_rate, [LINE_WIDTH] * len(joints))


def log_torques(rec: rr.RecordingStream, predictions: Mapping[str, LimbPredictions],
                full_rate: bool = False) -> None:
    """Per joint: measured and predicted torques in one entity, residuals in another [N·m]
    (one entity of several series shares its time column: half the file of one per series)."""
    for limb_name, pred in predictions.items():
        series = list(pred.predicted)
        colors = [series_color(s) for s in series]
        stacked = np.stack([pred.predicted[s] for s in series], axis=-1)  # (N, n, S)
        for k, joint in enumerate(pred.joints):
            measured = pred.measured[:, k]
            _send(rec, paths.torques(limb_name, joint), pred.t_s,
                  np.column_stack([measured, stacked[:, k]]), ["measured", *series],
                  [MEASURED_COLOR, *colors], full_rate,
                  [MEASURED_WIDTH] + [LINE_WIDTH] * len(series))
            _send(rec, paths.residuals(limb_name, joint), pred.t_s,
                  measured[:, None] - stacked[:, k], series, colors, full_rate,
                  [LINE_WIDTH] * len(series))


def log_imu(rec: rr.RecordingStream, recording: Recording, sig: ConditionedSignals,
            full_rate: bool = False) -> None:
    """Raw (light tints) and filtered gyro [rad/s] and specific force [m/s²], filtered ω̇
    [rad/s²]."""
    imu = recording.imu
    if imu is None:
        return
    t0 = recording.joints.t_ns[0]
    t_raw = (imu.t_ns - t0) * 1e-9
    axes = ("x", "y", "z")
    raw_axes = [f"{a} raw" for a in axes]
    _send(rec, paths.imu("angular_velocity", "raw"), t_raw, imu.angular_velocity, raw_axes,
          RAW_AXIS_COLORS, full_rate)
    _send(rec, paths.imu("specific_force", "raw"), t_raw, imu.linear_acceleration, raw_axes,
          RAW_AXIS_COLORS, full_rate)
    filtered = {"angular_velocity": sig.omega, "angular_acceleration": sig.omega_dot,
                "specific_force": sig.specific_force}
    for signal, values in filtered.items():
        if values is not None:
            _send(rec, paths.imu(signal, "filtered"), sig.t_s, values, axes, AXIS_COLORS,
                  full_rate)


def log_true_contacts(rec: rr.RecordingStream, recording: Recording,
                      full_rate: bool = False) -> None:
    """The simulator's true contact force of every foot that has one [N]."""
    t0 = recording.joints.t_ns[0]
    for foot, wrench in recording.contacts.items():
        _send(rec, paths.contact(foot, "true"), (wrench.t_ns - t0) * 1e-9, wrench.force,
              ("fx", "fy", "fz"), AXIS_COLORS, full_rate)


def log_estimated_contacts(rec: rr.RecordingStream, estimated: Mapping[str, FootForces],
                           full_rate: bool = False) -> None:
    """The contact forces estimated from the identified dynamics, with the truth low-passed the
    same way (Fig. 5) [N]."""
    for foot, forces in estimated.items():
        _send(rec, paths.contact(foot, "estimated"), forces.t_s, forces.estimated,
              ("fx", "fy", "fz"), AXIS_COLORS, full_rate)
        if forces.truth is not None:
            _send(rec, paths.contact(foot, "true_lowpass"), forces.t_s, forces.truth,
                  ("fx truth (low-pass)", "fy truth (low-pass)", "fz truth (low-pass)"),
                  RAW_AXIS_COLORS, full_rate)


def log_holdout_marker(rec: rr.RecordingStream, sig: ConditionedSignals, n_id: int) -> None:
    """A text event where the held-out part starts (the first ``n_id`` samples are the
    identification part)."""
    rec.send_columns(
        paths.EVENTS,
        indexes=[rr.TimeColumn("time", duration=sig.t_s[[0]])],
        columns=rr.TextLog.columns(text=["identification part starts"], level=["INFO"]),
    )
    if n_id < sig.t_s.shape[0]:
        rec.send_columns(
            paths.EVENTS,
            indexes=[rr.TimeColumn("time", duration=sig.t_s[[n_id]])],
            columns=rr.TextLog.columns(text=["held-out part starts"], level=["INFO"]),
        )
