"""The report's figures, drawn with matplotlib's object API on the Agg canvas (no pyplot).

Every figure puts its legend outside the axes (below them), so that no legend covers data;
every residual axis is scaled on the samples the methods used (the velocity reversals, left out
of identification and validation, would set it otherwise).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from legid.analysis import TRUTH, Analysis, Conditioned, LimbAnalysis
from legid.predictions import LimbPredictions, series_color
from legid.sample_selection import usable_samples

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from legid.contact_forces import FootForces

#: At most this many samples per drawn line: a figure cannot show more, and Agg stays fast.
MAX_POINTS = 4000
HOLDOUT_SHADE = "#e3e3e3"
#: Percentiles of the used samples' residuals that set a residual axis.
RESIDUAL_PERCENTILES = (0.5, 99.5)


def _stride(n: int) -> slice:
    return slice(None, None, max(1, n // MAX_POINTS))


def _short(value: float, _position: float) -> str:
    """A tick label with 2 significant digits (``2e-05``), so that no axis needs an offset."""
    return f"{value:.2g}"


def _legend_below(fig: Figure, axes: Any, ncol: int | None = None) -> None:
    """One legend for the figure, below every axis (outside the data, clear of the titles)."""
    handles, labels = [], []
    for ax in np.ravel(axes):
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            if label not in labels:
                handles.append(h)
                labels.append(label)
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=ncol or len(labels),
                   fontsize=8, frameon=False)


def used_samples(analysis: Analysis, inputs: Conditioned, limb: LimbAnalysis
                 ) -> NDArray[np.bool_]:
    """(N, n) the rows the limb's methods used, per joint (that joint moving: its reversals
    left out)."""
    return usable_samples(inputs.signals, limb.dynamics.columns, limb=limb.limb.name,
                          options=analysis.options, rate_hz=analysis.setup.rate_hz)


def best_method(limb: LimbAnalysis) -> str:
    """The method with the smallest worst-joint held-out error (the first when none has one)."""
    scores = {m: float(np.max(o.holdout_rms / limb.torque_rms))
              for m, o in limb.methods.items()
              if o.holdout_rms is not None and limb.torque_rms is not None}
    return min(scores, key=scores.__getitem__) if scores else next(iter(limb.methods))


def torque_figure(figure_cls: type[Figure], pred: LimbPredictions, used: NDArray[np.bool_],
                  best: str) -> Figure:
    """Per joint: measured vs the best method's (and the truth's) prediction, then one residual
    panel per method (shared axis per joint, scaled on the used samples)."""
    methods = [m for m in pred.predicted if m != TRUTH]
    n, cols = len(pred.joints), 1 + len(methods)
    fig = figure_cls(figsize=(3.2 * cols + 1.5, 1.9 * n + 1.0), layout="constrained")
    axes = fig.subplots(n, cols, sharex=True, squeeze=False)
    rows = _stride(pred.t_s.shape[0])
    t = pred.t_s[rows]
    n_id = pred.n_identification
    t_hold = pred.t_s[n_id] if n_id < pred.t_s.shape[0] else None
    for k, joint in enumerate(pred.joints):
        fit = axes[k, 0]
        fit.plot(t, pred.measured[rows, k], color="black", lw=1.4, label="measured")
        fit.plot(t, pred.predicted[best][rows, k], color=series_color(best), lw=0.9,
                 label=f"{best} (best held-out)")
        if TRUTH in pred.predicted:
            fit.plot(t, pred.predicted[TRUTH][rows, k], ":", color=series_color(TRUTH), lw=1.0,
                     label="truth")
        fit.set_ylabel(f"{joint}\nτ [N·m]", fontsize=8)
        residuals = {m: pred.residual(m)[:, k] for m in methods}
        used_k = used[:, k] if used.ndim == 2 else used
        chosen = [r[used_k] for r in residuals.values() if used_k.any()]
        lo, hi = (np.percentile(np.concatenate(chosen), RESIDUAL_PERCENTILES) if chosen
                  else (-1.0, 1.0))
        pad = 0.15 * (hi - lo) + 1e-12
        for c, (method, residual) in enumerate(residuals.items(), start=1):
            ax = axes[k, c]
            shown = np.where(used_k, residual, np.nan)[rows]  # the reversals left out: gaps
            ax.plot(t, shown, color=series_color(method), lw=0.7, label=method)
            ax.set_ylim(lo - pad, hi + pad)
            ax.yaxis.set_major_formatter(_short)  # no offset text over the title
            if k == 0:
                ax.set_title(f"{method}: measured − predicted [N·m]", fontsize=8)
        for ax in axes[k]:
            if t_hold is not None:
                ax.axvspan(t_hold, pred.t_s[-1], color=HOLDOUT_SHADE, zorder=0)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
    axes[0, 0].set_title("torque [N·m]", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]", fontsize=8)
    fig.suptitle(f"{pred.limb}: torque fit and residuals (shaded: held out; residuals only "
                 "where every joint moves)", fontsize=9)
    _legend_below(fig, axes)
    return fig


def parameter_figure(figure_cls: type[Figure], limb: LimbAnalysis) -> Figure:
    """With truth: (estimate − truth)/σ of every base parameter per method, the ±3 band shaded
    (one unit-free axis); without: σ/|estimate|, how well each is determined."""
    n_b = len(limb.base.names)
    methods = list(limb.methods)
    fig = figure_cls(figsize=(max(8.0, 0.3 * n_b + 2), 3.8), layout="constrained")
    ax = fig.subplots()
    x = np.arange(n_b)
    width = 0.8 / max(1, len(methods))
    truth = limb.true_values
    for i, method in enumerate(methods):
        r = limb.methods[method].result
        with np.errstate(divide="ignore", invalid="ignore"):
            y = ((r.estimates - truth) / r.std_errors if truth is not None
                 else r.std_errors / np.abs(r.estimates))
        ax.plot(x - 0.4 + (i + 0.5) * width, y, "o", ms=3.5, color=series_color(method),
                label=method)
    if truth is not None:
        ax.axhspan(-3, 3, color="#dff0df", zorder=0, label="±3σ")
        ax.axhline(0, color="black", lw=0.6)
        ax.set_yscale("symlog", linthresh=3.0, linscale=1.5)
        ticks = [t for t in (1, 3, 10, 30, 100, 300, 1000, 10000)
                 if t <= max(3.0, float(np.nanmax(np.abs(ax.get_ylim()))))]
        ax.set_yticks([0, *ticks, *(-t for t in ticks)],
                      ["0", *map(str, ticks), *(f"−{t}" for t in ticks)])
        ax.set_ylabel("(estimate − truth) / σ")
        title = "normalized error of every base parameter (within ±3: as the σ says)"
    else:
        ax.set_yscale("log")
        ax.set_ylabel("σ / |estimate|")
        title = "relative standard error of every base parameter (no truth in the log)"
    ax.set_xticks(x, limb.base.names, rotation=90, fontsize=7)
    ax.set_title(f"{limb.limb.name}: {title}", fontsize=9)
    ax.grid(alpha=0.3)
    _legend_below(fig, ax)
    return fig


def holdout_figure(figure_cls: type[Figure], analysis: Analysis) -> Figure:
    """Held-out torque RMS error per joint and method, in % of the joint's torque RMS."""
    joints = [(name, j, limb) for name, limb in analysis.limbs.items()
              for j in range(len(limb.limb.joints))]
    methods = list(analysis.options.methods)
    fig = figure_cls(figsize=(max(8.0, 0.45 * len(joints) + 2), 3.8), layout="constrained")
    ax = fig.subplots()
    width = 0.8 / max(1, len(methods))
    for i, method in enumerate(methods):
        xs, ys = [], []
        for x, (_, j, limb) in enumerate(joints):
            outcome = limb.methods.get(method)
            if outcome is None or outcome.holdout_rms is None or limb.torque_rms is None:
                continue
            xs.append(x - 0.4 + (i + 0.5) * width)
            ys.append(100.0 * outcome.holdout_rms[j] / limb.torque_rms[j])
        if xs:
            ax.bar(xs, ys, width, color=series_color(method), label=method)
    ax.set_xticks(np.arange(len(joints)), [limb.limb.joints[j] for _, j, limb in joints],
                  fontsize=7, rotation=90)
    ax.set_yscale("log")
    ax.set_ylabel("held-out RMS error [% of torque RMS]")
    ax.set_title("torque prediction error on the held-out part", fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    _legend_below(fig, ax)
    return fig


def conditioning_figure(figure_cls: type[Figure], analysis: Analysis) -> Figure:
    """The condition number of every solve, per limb and method."""
    fig = figure_cls(figsize=(10, 3.8), layout="constrained")
    ax = fig.subplots()
    labels: list[str] = []
    for name, limb in analysis.limbs.items():
        for method, outcome in limb.methods.items():
            cond = np.asarray(outcome.result.condition_numbers, dtype=np.float64)
            x = len(labels) + (np.arange(cond.size) + 0.5) / max(1, cond.size) * 0.8 - 0.4
            ax.plot(x, cond, "o", color=series_color(method),
                    label=method if method not in ax.get_legend_handles_labels()[1] else None)
            labels.append(f"{name} {method}")
    ax.set_xticks(np.arange(len(labels)), labels, fontsize=7, rotation=90)
    ax.set_yscale("log")
    ax.set_ylabel("condition number")
    ax.set_title("one point per solve (direct: 1; E-B: one per link, base link first)",
                 fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    _legend_below(fig, ax)
    return fig


def signal_figure(figure_cls: type[Figure], inputs: Conditioned, name: str,
                  joints: tuple[str, ...]) -> Figure:
    """Raw (grey) and filtered q, q̇, q̈ per joint; axes set by the filtered signal."""
    raw, sig = inputs.recording.joints, inputs.signals
    t_raw = (raw.t_ns - raw.t_ns[0]) * 1e-9
    q_raw = np.asarray(raw.position, dtype=np.float64)
    dq_raw = (np.asarray(raw.velocity, dtype=np.float64) if raw.velocity is not None
              else np.gradient(q_raw, t_raw, axis=0))
    ddq_raw = np.gradient(dq_raw, t_raw, axis=0)
    quantities = (("q [rad]", q_raw, sig.q), ("q̇ [rad/s]", dq_raw, sig.dq),
                  ("q̈ [rad/s²]", ddq_raw, sig.ddq))
    fig = figure_cls(figsize=(12, 1.9 * len(joints) + 1.0), layout="constrained")
    axes = fig.subplots(len(joints), 3, sharex=True, squeeze=False)
    r_raw, r_sig = _stride(t_raw.shape[0]), _stride(sig.t_s.shape[0])
    for k, joint in enumerate(joints):
        i_raw, i_sig = raw.names.index(joint), sig.joint_names.index(joint)
        for c, (label, raw_values, filtered) in enumerate(quantities):
            ax = axes[k, c]
            ax.plot(t_raw[r_raw], raw_values[r_raw, i_raw], color="#a0a0a0", lw=0.6,
                    label="raw (q̈: finite differences)")
            ax.plot(sig.t_s[r_sig], filtered[r_sig, i_sig], color="#1f77b4", lw=0.9,
                    label="filtered")
            lo, hi = np.nanpercentile(filtered[:, i_sig], [0.5, 99.5])
            pad = 0.25 * (hi - lo) + 1e-9
            ax.set_ylim(lo - pad, hi + pad)  # raw q̈ noise would hide the filtered signal
            ax.set_ylabel(f"{joint}\n{label}" if c == 0 else label, fontsize=8)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]", fontsize=8)
    fig.suptitle(f"{name}: joint signals", fontsize=9)
    _legend_below(fig, axes)
    return fig


def contact_figure(figure_cls: type[Figure], inputs: Conditioned) -> Figure:
    """The log's true contact forces per foot."""
    contacts = inputs.recording.contacts
    t0 = inputs.recording.joints.t_ns[0]
    fig = figure_cls(figsize=(10, 1.8 * len(contacts) + 1.0), layout="constrained")
    axes = fig.subplots(len(contacts), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (foot, wrench) in zip(axes, contacts.items(), strict=True):
        t = (wrench.t_ns - t0) * 1e-9
        for i, axis in enumerate("xyz"):
            ax.plot(t, wrench.force[:, i], lw=0.8, label=f"f_{axis}")
        ax.set_ylabel(f"{foot}\nforce [N]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    _legend_below(fig, axes)
    return fig


def contact_estimate_figure(figure_cls: type[Figure], forces: Mapping[str, FootForces]
                            ) -> Figure:
    """Per foot: estimated vs true vertical force, and the estimate's error beside it."""
    fig = figure_cls(figsize=(12, 1.8 * len(forces) + 1.0), layout="constrained")
    axes = fig.subplots(len(forces), 2, sharex=True, squeeze=False,
                        gridspec_kw={"width_ratios": [2, 1]})
    for (ax, err), (foot, f) in zip(axes, forces.items(), strict=True):
        if f.truth is not None:
            ax.plot(f.t_s, f.truth[:, 2], color="black", lw=1.2, label="true (low-pass)")
            error = np.where(f.evaluated, f.estimated[:, 2] - f.truth[:, 2], np.nan)
            err.plot(f.t_s, error, color=series_color("eb"), lw=0.8, label="estimated − true")
            err.axhline(0, color="black", lw=0.6)
        ax.plot(f.t_s, f.estimated[:, 2], color=series_color("eb"), lw=1.0, ls="-.",
                label="estimated")
        ax.set_ylabel(f"{foot}\nf_z [N]", fontsize=8)
        err.set_ylabel("error [N]", fontsize=8)
        for a in (ax, err):
            a.grid(alpha=0.3)
            a.tick_params(labelsize=7)
    for a in axes[-1]:
        a.set_xlabel("time [s]", fontsize=8)
    _legend_below(fig, axes)
    return fig


__all__ = [
    "best_method",
    "conditioning_figure",
    "contact_estimate_figure",
    "contact_figure",
    "holdout_figure",
    "parameter_figure",
    "signal_figure",
    "torque_figure",
    "used_samples",
]
