"""The static report: ``report.md`` with PNG figures of the fits, residuals, parameters and
contact forces (``legid-analyze LOG --report DIR``).

matplotlib is the optional ``report`` extra; it is imported lazily, drawn with its object API
and the Agg canvas (no pyplot, no global state, no display needed). Figures:

- ``torque_fit_<limb>.png``: per joint, measured vs predicted torque of every method (and the
  truth) and the residuals, identification part unshaded, held-out part shaded (Figs. 3–4);
- ``parameters_<limb>.png``: every method's base-parameter estimate ± 3σ beside the truth;
- ``holdout_rms.png``: held-out torque RMS per joint and method, relative to the torque RMS;
- ``conditioning.png``: condition number of every solve (log scale);
- ``signals_<limb>.png``: raw and filtered q, q̇, q̈;
- ``contacts.png``: true contact forces, where the log has them.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from legid.analysis import TRUTH, Analysis, Conditioned
from legid.errors import UsageError
from legid.outputs import AtomicFolder
from legid.predictions import LimbPredictions, predict_torques, series_color
from legid.summary import markdown_summary

if TYPE_CHECKING:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from legid.contact_forces import FootForces

REPORT_NAME = "report.md"
DPI = 110
#: At most this many samples per drawn line: a figure cannot show more, and Agg stays fast.
MAX_POINTS = 4000
HOLDOUT_SHADE = "#d9d9d9"


def write_report(
    analysis: Analysis,
    directory: str | os.PathLike[str],
    *,
    force: bool = False,
    predictions: Mapping[str, LimbPredictions] | None = None,
    contact_forces: Mapping[str, FootForces] | None = None,
) -> Path:
    """Write ``report.md`` and its PNG figures into ``directory``; return the page's path.

    The folder is built beside the target under a temporary name and renamed, so a failure
    leaves no half-written report. With ``force`` an existing report folder (one that holds a
    ``report.md``, or an empty one) is replaced; any other existing folder is refused.

    Args:
        analysis: what :func:`legid.analyze` returned (a whole log).
        directory: the report folder to create.
        force: replace an existing report folder.
        predictions: torques from :func:`legid.predictions.predict_torques` (computed when None).
        contact_forces: estimated foot contact forces to plot against the truth (Fig. 5).
    Raises:
        UsageError: matplotlib is missing, or the log was analyzed block by block.
        OutputError: the folder exists (see ``force``) or cannot be written.
    """
    inputs = analysis.whole("the report")
    figure_cls, canvas_cls = _matplotlib()
    with AtomicFolder(directory, force=force, marker=REPORT_NAME) as out:
        predicted = predict_torques(analysis) if predictions is None else predictions
        figures = _draw_all(analysis, inputs, predicted, out.temp, figure_cls, canvas_cls,
                            contact_forces or {})
        (out.temp / REPORT_NAME).write_text(_page(analysis, figures), encoding="utf-8")
    return Path(directory) / REPORT_NAME


def _matplotlib() -> tuple[type[Figure], type[FigureCanvasAgg]]:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as err:
        raise UsageError(
            "the report needs matplotlib, which is not installed: pip install "
            "'legid[report]' (or write no report)"
        ) from err
    return Figure, FigureCanvasAgg


def _save(fig: Figure, canvas_cls: type[FigureCanvasAgg], path: Path) -> None:
    canvas_cls(fig)
    fig.savefig(path, dpi=DPI)


def _stride(n: int) -> slice:
    return slice(None, None, max(1, n // MAX_POINTS))


def _draw_all(
    analysis: Analysis,
    inputs: Conditioned,
    predictions: Mapping[str, LimbPredictions],
    folder: Path,
    figure_cls: type[Figure],
    canvas_cls: type[FigureCanvasAgg],
    contact_forces: Mapping[str, FootForces],
) -> dict[str, list[tuple[str, str]]]:
    """Draw every figure; return section -> [(caption, file name)]."""
    sections: dict[str, list[tuple[str, str]]] = {"fits": [], "parameters": [], "signals": [],
                                                  "validation": [], "contacts": []}
    for name, pred in predictions.items():
        file = f"torque_fit_{name}.png"
        _save(_torque_figure(figure_cls, pred), canvas_cls, folder / file)
        sections["fits"].append((f"{name}: measured vs predicted torque and residuals", file))
    for name, limb in analysis.limbs.items():
        file = f"parameters_{name}.png"
        _save(_parameter_figure(figure_cls, analysis, name), canvas_cls, folder / file)
        sections["parameters"].append((f"{name}: base-parameter estimates ± 3σ", file))
        file = f"signals_{name}.png"
        _save(_signal_figure(figure_cls, inputs, name, limb.limb.joints), canvas_cls,
              folder / file)
        sections["signals"].append((f"{name}: raw and filtered joint signals", file))
    _save(_holdout_figure(figure_cls, analysis), canvas_cls, folder / "holdout_rms.png")
    sections["validation"].append(("held-out torque RMS / torque RMS", "holdout_rms.png"))
    _save(_conditioning_figure(figure_cls, analysis), canvas_cls, folder / "conditioning.png")
    sections["validation"].append(("condition number of every solve", "conditioning.png"))
    if inputs.recording.contacts:
        _save(_contact_figure(figure_cls, inputs), canvas_cls, folder / "contacts.png")
        sections["contacts"].append(("true foot contact forces", "contacts.png"))
    if contact_forces:
        _save(_contact_estimate_figure(figure_cls, contact_forces), canvas_cls,
              folder / "contact_forces.png")
        sections["contacts"].append(
            ("vertical contact force: estimated from the identified dynamics vs true (Fig. 5)",
             "contact_forces.png"))
    return sections


def _contact_estimate_figure(figure_cls: type[Figure], forces: Mapping[str, FootForces]) -> Figure:
    fig = figure_cls(figsize=(10, 1.8 * len(forces) + 0.6), layout="constrained")
    axes = fig.subplots(len(forces), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (foot, f) in zip(axes, forces.items(), strict=True):
        if f.truth is not None:
            ax.plot(f.t_s, f.truth[:, 2], color="black", lw=1.2, label="true (low-pass)")
        ax.plot(f.t_s, f.estimated[:, 2], color=series_color("eb"), lw=1.0,
                ls="-.", label="estimated")
        ax.set_ylabel(f"{foot}\nf_z [N]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("time [s]")
    return fig


def _torque_figure(figure_cls: type[Figure], pred: LimbPredictions) -> Figure:
    n = len(pred.joints)
    fig = figure_cls(figsize=(12, 2.2 * n + 0.6), layout="constrained")
    axes = fig.subplots(n, 2, sharex=True, squeeze=False)
    rows = _stride(pred.t_s.shape[0])
    t = pred.t_s[rows]
    t_hold = pred.t_s[pred.n_identification] if pred.n_identification < pred.t_s.shape[0] else None
    for k, joint in enumerate(pred.joints):
        fit, res = axes[k]
        fit.plot(t, pred.measured[rows, k], color="black", lw=1.6, label="measured")
        for series, values in pred.predicted.items():
            style = ":" if series == TRUTH else "-"
            fit.plot(t, values[rows, k], style, color=series_color(series), lw=0.9, label=series)
            res.plot(t, pred.measured[rows, k] - values[rows, k], style,
                     color=series_color(series), lw=0.8, label=series)
        fit.set_ylabel(f"{joint}\nτ [N·m]")
        res.set_ylabel("residual [N·m]")
        for ax in (fit, res):
            if t_hold is not None:
                ax.axvspan(t_hold, pred.t_s[-1], color=HOLDOUT_SHADE, zorder=0)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[0, 0].set_title(f"{pred.limb}: measured vs predicted torque (shaded: held out)")
    axes[0, 1].set_title("measured − predicted")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    return fig


def _parameter_figure(figure_cls: type[Figure], analysis: Analysis, name: str) -> Figure:
    limb = analysis.limbs[name]
    n_b = len(limb.base.names)
    methods = list(limb.methods)
    fig = figure_cls(figsize=(max(8.0, 0.32 * n_b + 2), 4.2), layout="constrained")
    ax = fig.subplots()
    x = np.arange(n_b)
    width = 0.8 / max(1, len(methods))
    for i, method in enumerate(methods):
        r = limb.methods[method].result
        ax.errorbar(x - 0.4 + (i + 0.5) * width, r.estimates, yerr=3 * r.std_errors, fmt="o",
                    ms=3, lw=0.8, color=series_color(method), label=method)
    if limb.true_values is not None:
        ax.plot(x, limb.true_values, "_", ms=14, mew=2, color="black", label="truth")
    finite = np.concatenate([np.abs(limb.methods[m].result.estimates) for m in methods])
    finite = finite[np.isfinite(finite) & (finite > 0)]
    ax.set_yscale("symlog", linthresh=float(np.percentile(finite, 20)) if finite.size else 1e-3)
    ax.set_xticks(x, limb.base.names, rotation=90, fontsize=7)
    ax.set_ylabel("value [SI] (symlog)")
    ax.set_title(f"{name}: base parameters, estimate ± 3σ per method" +
                 (" beside the truth" if limb.true_values is not None else ""))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=len(methods) + 1)
    return fig


def _holdout_figure(figure_cls: type[Figure], analysis: Analysis) -> Figure:
    fig = figure_cls(figsize=(10, 3.8), layout="constrained")
    ax = fig.subplots()
    labels: list[str] = []
    methods = list(analysis.options.methods)
    width = 0.8 / max(1, len(methods))
    offset = 0
    for name, limb in analysis.limbs.items():
        labels += [f"{name}\n{j}" for j in limb.limb.joints]
        x = offset + np.arange(len(limb.limb.joints))
        for i, method in enumerate(methods):
            outcome = limb.methods.get(method)
            if outcome is None or outcome.holdout_rms is None or limb.torque_rms is None:
                continue
            ax.bar(x - 0.4 + (i + 0.5) * width, outcome.holdout_rms / limb.torque_rms, width,
                   color=series_color(method), label=method if offset == 0 else None)
        offset += len(limb.limb.joints)
    ax.set_xticks(np.arange(len(labels)), labels, fontsize=6)
    ax.set_yscale("log")
    ax.set_ylabel("held-out RMS / torque RMS")
    ax.set_title("torque prediction error on the held-out part")
    ax.grid(alpha=0.3, axis="y")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, ncol=len(methods))
    return fig


def _conditioning_figure(figure_cls: type[Figure], analysis: Analysis) -> Figure:
    fig = figure_cls(figsize=(10, 3.6), layout="constrained")
    ax = fig.subplots()
    labels: list[str] = []
    for name, limb in analysis.limbs.items():
        for method, outcome in limb.methods.items():
            cond = np.asarray(outcome.result.condition_numbers, dtype=np.float64)
            x = len(labels) + np.arange(cond.size) / max(1, cond.size) * 0.8 - 0.4 + 0.4 / max(
                1, cond.size)
            ax.plot(x, cond, "o", color=series_color(method))
            labels.append(f"{name}\n{method}")
    ax.set_xticks(np.arange(len(labels)), labels, fontsize=6, rotation=90)
    ax.set_yscale("log")
    ax.set_ylabel("condition number")
    ax.set_title("one point per solve (direct: 1; E-B: one per link, base link first)")
    ax.grid(alpha=0.3, axis="y")
    return fig


def _signal_figure(
    figure_cls: type[Figure], inputs: Conditioned, name: str, joints: tuple[str, ...]
) -> Figure:
    raw, sig = inputs.recording.joints, inputs.signals
    t_raw = (raw.t_ns - raw.t_ns[0]) * 1e-9
    q_raw = np.asarray(raw.position, dtype=np.float64)
    dq_raw = (np.asarray(raw.velocity, dtype=np.float64) if raw.velocity is not None
              else np.gradient(q_raw, t_raw, axis=0))
    ddq_raw = np.gradient(dq_raw, t_raw, axis=0)
    quantities = (("q [rad]", q_raw, sig.q), ("q̇ [rad/s]", dq_raw, sig.dq),
                  ("q̈ [rad/s²]", ddq_raw, sig.ddq))
    fig = figure_cls(figsize=(12, 2.0 * len(joints) + 0.6), layout="constrained")
    axes = fig.subplots(len(joints), 3, sharex=True, squeeze=False)
    r_raw, r_sig = _stride(t_raw.shape[0]), _stride(sig.t_s.shape[0])
    for k, joint in enumerate(joints):
        i_raw, i_sig = raw.names.index(joint), sig.joint_names.index(joint)
        for c, (label, raw_values, filtered) in enumerate(quantities):
            ax = axes[k, c]
            ax.plot(t_raw[r_raw], raw_values[r_raw, i_raw], color="#a0a0a0", lw=0.6, label="raw")
            ax.plot(sig.t_s[r_sig], filtered[r_sig, i_sig], color="#1f77b4", lw=0.9,
                    label="filtered")
            lo, hi = np.nanpercentile(filtered[:, i_sig], [0.5, 99.5])
            pad = 0.25 * (hi - lo) + 1e-9
            ax.set_ylim(lo - pad, hi + pad)  # raw q̈ noise would hide the filtered signal
            ax.set_ylabel(f"{joint}\n{label}" if c == 0 else label)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[0, 0].set_title(f"{name}: raw (grey, q̈ by finite differences) and filtered")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    return fig


def _contact_figure(figure_cls: type[Figure], inputs: Conditioned) -> Figure:
    contacts = inputs.recording.contacts
    t0 = inputs.recording.joints.t_ns[0]
    fig = figure_cls(figsize=(10, 2.0 * len(contacts) + 0.6), layout="constrained")
    axes = fig.subplots(len(contacts), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (foot, wrench) in zip(axes, contacts.items(), strict=True):
        t = (wrench.t_ns - t0) * 1e-9
        for i, axis in enumerate("xyz"):
            ax.plot(t, wrench.force[:, i], lw=0.8, label=f"f{axis}")
        ax.set_ylabel(f"{foot}\nforce [N]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3)
    axes[-1].set_xlabel("time [s]")
    return fig


def _page(analysis: Analysis, sections: Mapping[str, list[tuple[str, str]]]) -> str:
    titles = {"fits": "Torque fits (Figs. 3–4)", "validation": "Validation and conditioning",
              "parameters": "Base parameters", "signals": "Joint signals",
              "contacts": "Contact forces"}
    parts = [markdown_summary(analysis).rstrip()]
    for key in ("fits", "validation", "parameters", "signals", "contacts"):
        figures = sections.get(key, [])
        if not figures:
            continue
        parts.append(f"## {titles[key]}")
        parts += [f"![{caption}]({file})" for caption, file in figures]
    return "\n\n".join(parts) + "\n"


__all__ = ["REPORT_NAME", "write_report"]
