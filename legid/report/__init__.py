"""The static report (``legid-analyze LOG --report DIR``): ``report.md`` with PNG figures, and
``report.html``, the same page in one self-contained file (figures embedded).

matplotlib is the optional ``report`` extra; it is imported lazily. Figures
(:mod:`legid.report.figures`):

- ``torque_fit_<limb>.png``: per joint, measured vs the best method's prediction (and the
  truth), then one residual panel per method, scaled on the samples the methods used; held-out
  part shaded (Figs. 3–4);
- ``parameters_<limb>.png``: (estimate − truth)/σ of every base parameter per method (without
  truth: σ/|estimate|);
- ``holdout_rms.png``: held-out torque RMS error per joint and method, % of the torque RMS;
- ``conditioning.png``: condition number of every solve (log scale);
- ``signals_<limb>.png``: raw and filtered q, q̇, q̈;
- ``contacts.png``: true contact forces; ``contact_forces.png``: estimated vs true vertical
  force per foot, with the error beside it (Fig. 5).

Figures that would be empty (no identification: contact forces from ``params`` only) are left
out, and the page says so.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from legid.analysis import Analysis, Conditioned
from legid.errors import UsageError
from legid.outputs import AtomicFolder
from legid.predictions import LimbPredictions, predict_torques
from legid.report import figures as fg
from legid.report.page import HTML_NAME, REPORT_NAME, html_page, markdown_page

if TYPE_CHECKING:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from legid.contact_forces import FootForces

DPI = 110


def write_report(
    analysis: Analysis,
    directory: str | os.PathLike[str],
    *,
    force: bool = False,
    predictions: Mapping[str, LimbPredictions] | None = None,
    contact_forces: Mapping[str, FootForces] | None = None,
) -> Path:
    """Write ``report.md``, ``report.html`` and the PNG figures into ``directory``; return the
    Markdown page's path.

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
        sections = _draw_all(analysis, inputs, predicted, out.temp, figure_cls, canvas_cls,
                             contact_forces or {})
        markdown = markdown_page(analysis, sections)
        (out.temp / REPORT_NAME).write_text(markdown, encoding="utf-8")
        (out.temp / HTML_NAME).write_text(
            html_page(markdown, out.temp, f"legid: {Path(analysis.source).name}"),
            encoding="utf-8")
    return Path(directory) / REPORT_NAME


def _matplotlib() -> tuple[type[Figure], type[FigureCanvasAgg]]:
    try:
        import markdown_it  # noqa: F401  (the HTML page)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as err:
        raise UsageError(
            f"the report needs {err.name or 'matplotlib'}, which is not installed: pip install "
            "'legid[report]' (or write no report)"
        ) from err
    return Figure, FigureCanvasAgg


def _save(fig: Figure, canvas_cls: type[FigureCanvasAgg], path: Path) -> None:
    canvas_cls(fig)
    fig.savefig(path, dpi=DPI)


def _draw_all(
    analysis: Analysis,
    inputs: Conditioned,
    predictions: Mapping[str, LimbPredictions],
    folder: Path,
    figure_cls: type[Figure],
    canvas_cls: type[FigureCanvasAgg],
    contact_forces: Mapping[str, FootForces],
) -> dict[str, list[tuple[str, str]]]:
    """Draw every figure that has something to show; return section -> [(caption, file)]."""
    sections: dict[str, list[tuple[str, str]]] = {key: [] for key in
                                                  ("fits", "validation", "parameters",
                                                   "signals", "contacts")}

    def save(section: str, caption: str, file: str, fig: Figure) -> None:
        _save(fig, canvas_cls, folder / file)
        sections[section].append((caption, file))

    for name, limb in analysis.limbs.items():
        if not limb.methods:
            continue
        used = fg.used_samples(analysis, inputs, limb)
        best = fg.best_method(limb)
        if name in predictions:
            save("fits", f"{name}: measured vs predicted torque ({best}, the best held-out), "
                 "and every method's residual", f"torque_fit_{name}.png",
                 fg.torque_figure(figure_cls, predictions[name], used, best))
        save("parameters", f"{name}: base-parameter errors in σ" if limb.true_values
             is not None else f"{name}: relative standard errors", f"parameters_{name}.png",
             fg.parameter_figure(figure_cls, limb))
        save("signals", f"{name}: raw and filtered joint signals", f"signals_{name}.png",
             fg.signal_figure(figure_cls, inputs, name, limb.limb.joints))
    if any(o.holdout_rms is not None for limb in analysis.limbs.values()
           for o in limb.methods.values()):
        save("validation", "held-out torque RMS error, % of the joint's torque RMS",
             "holdout_rms.png", fg.holdout_figure(figure_cls, analysis))
    if any(limb.methods for limb in analysis.limbs.values()):
        save("validation", "condition number of every solve", "conditioning.png",
             fg.conditioning_figure(figure_cls, analysis))
    if inputs.recording.contacts:
        save("contacts", "true foot contact forces", "contacts.png",
             fg.contact_figure(figure_cls, inputs))
    if contact_forces:
        save("contacts", "vertical contact force: estimated from the identified dynamics vs "
             "true, and the error (Fig. 5)", "contact_forces.png",
             fg.contact_estimate_figure(figure_cls, contact_forces))
    return sections


__all__ = ["HTML_NAME", "REPORT_NAME", "write_report"]
