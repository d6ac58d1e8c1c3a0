"""Static content of the ``.rrd``: base parameters, condition numbers, held-out errors, the
Markdown summary.

Bar charts hold one value per base parameter (in ``BaseParameters.names`` order), per E-B step
or per joint. Parameters that a method could not identify (NaN) are drawn as 0 and listed in the
Markdown table; condition numbers are drawn as log10.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from legid.analysis import TRUTH, Analysis, LimbAnalysis
from legid.diagnostics import paths
from legid.diagnostics.style import rgb
from legid.predictions import series_color
from legid.summary import markdown_summary, parameter_table


def _bars(values: NDArray[np.float64]) -> NDArray[np.float64]:
    v = np.asarray(values, dtype=np.float64)
    return np.where(np.isfinite(v), v, 0.0)


def side_by_side(n: int, k: int, count: int) -> tuple[NDArray[np.float64], float]:
    """Bar positions of series ``k`` of ``count`` drawn side by side at each of ``n`` joints
    (joint j's group is centred on j), and the bar width."""
    width = 0.8 / max(count, 1)
    return np.arange(n, dtype=np.float64) + (k - 0.5 * (count - 1)) * width, width


def log_limb_parameters(rec: rr.RecordingStream, name: str, limb: LimbAnalysis) -> None:
    """One limb's truth and estimates per method side by side (one bar chart view), held-out
    RMS (bar charts) and its Markdown parameter table, followed by every solve's condition
    number (a line of text: a chart per method cost 4 kB of schema each for a few numbers)."""
    values = ([(TRUTH, limb.true_values)] if limb.true_values is not None else []) + [
        (method, outcome.result.estimates) for method, outcome in limb.methods.items()]
    for k, (series, v) in enumerate(values):
        x, width = side_by_side(len(v), k, len(values))
        rec.log(paths.parameters(name, series),
                rr.BarChart(_bars(v), color=rgb(series_color(series)), abscissa=x,
                            widths=np.full(x.shape, width)),
                static=True)
    holdout = [m for m, o in limb.methods.items() if o.holdout_rms is not None]
    for method, outcome in limb.methods.items():
        if outcome.holdout_rms is not None:
            x, width = side_by_side(len(outcome.holdout_rms), holdout.index(method),
                                    len(holdout))
            rec.log(paths.holdout_rms(name, method),
                    rr.BarChart(_bars(outcome.holdout_rms), color=rgb(series_color(method)),
                                abscissa=x, widths=np.full(x.shape, width)),
                    static=True)
    text = parameter_table(limb) + "\n\n" + condition_line(limb)
    rec.log(paths.parameter_table(name),
            rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)


def condition_line(limb: LimbAnalysis) -> str:
    """Markdown: the condition number of every solve of every method (E-B: base link first)."""
    parts = []
    for method, outcome in limb.methods.items():
        numbers = ", ".join(f"{c:.3g}" for c in outcome.result.condition_numbers)
        parts.append(f"{method} {numbers}")
    return "Condition numbers of the solves (E-B: one per step, base link first): " + \
        "; ".join(parts) + "."


def log_summary(rec: rr.RecordingStream, analysis: Analysis, extra_warnings: Sequence[str]) -> None:
    """The run's Markdown summary (inputs, options, results, warnings)."""
    text = markdown_summary(analysis, extra_warnings=extra_warnings)
    rec.log(paths.SUMMARY, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
