"""Time series of the ``.rrd``, each logged whole with ``send_columns`` on the ``time`` timeline
(seconds since the log's first joint stamp).

- joints: raw q (encoder), raw q̇ (the log's velocity, or a finite difference of q when it has
  none), raw q̈ (finite difference of the raw q̇: what differentiation without a filter gives),
  and the filtered q, q̇, q̈ the identification used;
- torques: the filtered measured torque, every method's prediction and the truth's, and the
  residuals, in one entity per joint (Figs. 3–4);
- IMU: raw and filtered gyro and specific force, filtered angular acceleration;
- contacts: the simulator's true contact forces where the log has them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from legid.diagnostics import paths
from legid.diagnostics.decimation import DISPLAY_RATE_HZ, Display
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
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class Span:
    """What one call logs: the whole log, or one block of a streamed log.

    Attributes:
        recording: the raw messages (of the block and its margins).
        signals: their conditioned signals.
        core: the rows of ``signals`` this span owns (consecutive spans tile the log).
        window: [start, stop) stamps [ns] of the raw messages this span owns (None: unbounded).
        display: the thinning rule (:mod:`legid.diagnostics.decimation`).
    """

    recording: Recording
    signals: ConditionedSignals
    core: slice
    window: tuple[int | None, int | None]
    display: Display

    @classmethod
    def whole(cls, recording: Recording, signals: ConditionedSignals,
              full_rate: bool = False) -> Span:
        """The whole log."""
        return cls(recording, signals, slice(0, signals.t_s.shape[0]), (None, None),
                   Display(int(recording.joints.t_ns[0]), full_rate))

    def signal_rows(self) -> IntArray:
        """The rows of ``signals`` to log (inside the core, thinned)."""
        rows = self.display.rows(self.signals.t_ns)
        inside: IntArray = rows[(rows >= self.core.start) & (rows < self.core.stop)]
        return inside

    def raw_rows(self, t_ns: NDArray[np.int64], rate_hz: float = DISPLAY_RATE_HZ) -> IntArray:
        """The messages stamped ``t_ns`` to log (inside the window, thinned)."""
        return self.display.rows(t_ns, window=self.window, rate_hz=rate_hz)

    def raw_rows_beside_signals(self, t_ns: NDArray[np.int64]) -> tuple[IntArray, bool]:
        """The messages stamped ``t_ns`` to log beside the conditioned rows, and whether they
        are the same instants (every kept conditioned stamp is a message stamp: raw and
        filtered can then share one entity and time column); else :meth:`raw_rows`."""
        kept = self.signals.t_ns[self.signal_rows()]
        at = np.searchsorted(t_ns, kept)
        shared = bool(np.all(at < t_ns.shape[0])
                      and np.array_equal(t_ns[np.minimum(at, t_ns.shape[0] - 1)], kept))
        return (at, True) if shared else (self.raw_rows(t_ns), False)

    def seconds(self, t_ns: NDArray[np.int64]) -> FloatArray:
        """Stamps [ns] as the ``time`` timeline (seconds since the log's first joint stamp)."""
        return np.asarray((np.asarray(t_ns) - self.display.t0_ns) * 1e-9, dtype=np.float64)


def _send(
    rec: rr.RecordingStream,
    entity: str,
    t_s: FloatArray,
    values: FloatArray,
    names: str | Sequence[str] | None,
    colors: str | Sequence[str],
    style: bool,
    widths: Sequence[float] | None = None,
) -> None:
    """One entity of 1 or k series: its static style (when ``style``: once per file; no
    ``names``: the views name the series), then the (K,) or (K, k) column of the samples
    already chosen."""
    if t_s.shape[0] == 0:
        return
    if style:
        names_ = [names] if isinstance(names, str) else names
        colors_ = [colors] if isinstance(colors, str) else list(colors)
        rec.log(entity, rr.SeriesLines(names=names_, colors=[rgb(c) for c in colors_],
                                       widths=list(widths) if widths is not None else None),
                static=True)
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn("time", duration=np.asarray(t_s))],
        columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)),
    )


def _finite_difference(t_s: FloatArray, x: FloatArray) -> FloatArray:
    if t_s.shape[0] < 2:
        return np.zeros_like(x)
    return np.asarray(np.gradient(x, t_s, axis=0))


def log_joint_signals(
    rec: rr.RecordingStream,
    span: Span,
    limbs: Mapping[str, Sequence[str]],
    style: bool = True,
) -> None:
    """Raw (faded grey) and filtered q [rad], q̇ [rad/s], q̈ [rad/s²] of the joints of every
    limb (limb name -> its joint names).

    When the conditioned samples are raw samples (no resampling: the usual case), raw and
    filtered share one entity per quantity (``joints/<limb>/<q|dq|ddq>``, the raw series
    first): one time column instead of two. Otherwise each has its own
    (``.../raw``, ``.../filtered``)."""
    raw, sig = span.recording.joints, span.signals
    t_raw = span.seconds(raw.t_ns)
    q_raw = np.asarray(raw.position, dtype=np.float64)
    dq_raw = (np.asarray(raw.velocity, dtype=np.float64) if raw.velocity is not None
              else _finite_difference(t_raw, q_raw))
    ddq_raw = _finite_difference(t_raw, dq_raw)
    raw_of = {"q": q_raw, "dq": dq_raw, "ddq": ddq_raw}
    filtered_of = {"q": sig.q, "dq": sig.dq, "ddq": sig.ddq}
    keep = span.signal_rows()
    keep_raw, shared = span.raw_rows_beside_signals(raw.t_ns)
    for limb_name, limb_joints in limbs.items():
        joints = list(limb_joints)
        n = len(joints)
        i_raw = np.array([raw.names.index(j) for j in joints], dtype=np.intp)
        i_sig = np.array([sig.joint_names.index(j) for j in joints], dtype=np.intp)
        raw_style = ([f"{j} raw" for j in joints], [RAW_COLOR] * n, [RAW_WIDTH] * n)
        style_ = (joints, list(JOINT_COLORS[:n]), [LINE_WIDTH] * n)
        for quantity in paths.QUANTITIES:
            r = raw_of[quantity][np.ix_(keep_raw, i_raw)]
            f = filtered_of[quantity][np.ix_(keep, i_sig)]
            if shared:
                _send(rec, paths.joint_signals(limb_name, quantity), sig.t_s[keep],
                      np.column_stack([r, f]), raw_style[0] + style_[0],
                      raw_style[1] + style_[1], style, raw_style[2] + style_[2])
                continue
            _send(rec, paths.joint_signal(limb_name, quantity, "raw"), t_raw[keep_raw], r,
                  raw_style[0], raw_style[1], style, raw_style[2])
            _send(rec, paths.joint_signal(limb_name, quantity, "filtered"), sig.t_s[keep], f,
                  style_[0], style_[1], style, style_[2])


def log_torques(rec: rr.RecordingStream, predictions: Mapping[str, LimbPredictions],
                rows: IntArray | None = None, style: bool = True) -> None:
    """Per joint: the measured torque, every prediction and every residual (measured −
    prediction) in one entity [N·m] (:func:`paths.torques`), at the samples ``rows`` of the
    predictions (None: every one).

    The joint's torque view and residual view both show this entity, each its own series
    (one time column and one style for both instead of two): the series are named and
    shown or hidden by the views (:mod:`legid.diagnostics.blueprint`)."""
    for limb_name, pred in predictions.items():
        keep = slice(None) if rows is None else rows
        series = list(pred.predicted)
        colors = [series_color(s) for s in series]
        stacked = np.stack([pred.predicted[s][keep] for s in series], axis=-1)  # (K, n, S)
        t_s = pred.t_s[keep]
        widths = [MEASURED_WIDTH] + [LINE_WIDTH] * (2 * len(series))
        for k, joint in enumerate(pred.joints):
            measured = pred.measured[keep, k]
            _send(rec, paths.torques(limb_name, joint), t_s,
                  np.column_stack([measured, stacked[:, k], measured[:, None] - stacked[:, k]]),
                  None, [MEASURED_COLOR, *colors, *colors], style, widths)


def log_imu(rec: rr.RecordingStream, span: Span, style: bool = True) -> None:
    """Raw (light tints) and filtered gyro [rad/s] and specific force [m/s²], filtered ω̇
    [rad/s²].

    When every kept conditioned stamp is an IMU stamp (the usual case), raw and filtered share
    one entity (:func:`paths.imu_signals`, raw first): one time column and one style instead of
    two. Otherwise each has its own (``.../raw``, ``.../filtered``)."""
    imu, sig = span.recording.imu, span.signals
    if imu is None:
        return
    keep = span.signal_rows()
    keep_raw, shared = span.raw_rows_beside_signals(imu.t_ns)
    t_raw = span.seconds(imu.t_ns)[keep_raw]
    axes = ["x", "y", "z"]
    raw_axes = [f"{a} raw" for a in axes]
    raw_of = {"angular_velocity": imu.angular_velocity,
              "specific_force": imu.linear_acceleration}
    filtered = {"angular_velocity": sig.omega, "angular_acceleration": sig.omega_dot,
                "specific_force": sig.specific_force}
    for signal, values in filtered.items():
        raw = raw_of.get(signal)
        r = None if raw is None else np.asarray(raw, dtype=np.float64)[keep_raw]
        if shared and r is not None and values is not None:
            _send(rec, paths.imu_signals(signal), sig.t_s[keep],
                  np.column_stack([r, values[keep]]), raw_axes + axes,
                  list(RAW_AXIS_COLORS) + list(AXIS_COLORS), style)
            continue
        if r is not None:
            _send(rec, paths.imu(signal, "raw"), t_raw, r, raw_axes, RAW_AXIS_COLORS, style)
        if values is not None:
            _send(rec, paths.imu(signal, "filtered"), sig.t_s[keep], values[keep], axes,
                  AXIS_COLORS, style)


def log_true_contacts(rec: rr.RecordingStream, span: Span, style: bool = True) -> None:
    """The simulator's true contact force of every foot that has one [N]."""
    for foot, wrench in span.recording.contacts.items():
        keep = span.raw_rows(wrench.t_ns)
        _send(rec, paths.contact(foot, "true"), span.seconds(wrench.t_ns)[keep],
              np.asarray(wrench.force)[keep], ("fx", "fy", "fz"), AXIS_COLORS, style)


def log_estimated_contacts(rec: rr.RecordingStream, estimated: Mapping[str, FootForces],
                           display: Display) -> None:
    """The contact forces estimated from the identified dynamics, with the truth low-passed the
    same way (Fig. 5) [N]."""
    for foot, forces in estimated.items():
        t_ns = display.t0_ns + np.round(np.asarray(forces.t_s) * 1e9).astype(np.int64)
        keep = display.rows(t_ns)
        _send(rec, paths.contact(foot, "estimated"), forces.t_s[keep], forces.estimated[keep],
              ("fx", "fy", "fz"), AXIS_COLORS, True)
        if forces.truth is not None:
            _send(rec, paths.contact(foot, "true_lowpass"), forces.t_s[keep],
                  forces.truth[keep],
                  ("fx truth (low-pass)", "fy truth (low-pass)", "fz truth (low-pass)"),
                  RAW_AXIS_COLORS, True)


def log_holdout_marker(rec: rr.RecordingStream, start_s: float | None,
                       holdout_s: float | None) -> None:
    """Text events where the identification part starts (the log's first conditioned sample,
    at ``start_s``) and where the held-out part starts (``holdout_s``; None: not in this span
    or no held-out part) [s]."""
    events = [(t, text) for t, text in ((start_s, "identification part starts"),
                                        (holdout_s, "held-out part starts")) if t is not None]
    if events:  # one chunk for both (each chunk carries its own schema)
        rec.send_columns(
            paths.EVENTS,
            indexes=[rr.TimeColumn("time", duration=np.array([t for t, _ in events],
                                                             dtype=np.float64))],
            columns=rr.TextLog.columns(text=[text for _, text in events],
                                       level=["INFO"] * len(events)),
        )
