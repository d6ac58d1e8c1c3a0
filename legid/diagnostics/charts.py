"""Static content of the ``.rrd``: the base-parameter tables (with the condition numbers), the
held-out errors, the Markdown summary.

The held-out bar charts hold one value per joint, every method's bars side by side; a value a
method could not compute (NaN) is drawn as 0.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from legid.analysis import Analysis, LimbAnalysis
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
    """One limb's Markdown parameter table (truth, estimates ± σ), followed by every solve's
    condition number.

    The estimates are not drawn as bar charts: a chart of SI values of mixed units showed
    nothing the table does not, and each chart cost ~8 kB of Arrow schema in the file."""
    text = parameter_table(limb) + "\n\n" + condition_line(limb)
    rec.log(paths.parameter_table(name),
            rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)


def log_holdout(rec: rr.RecordingStream, analysis: Analysis) -> None:
    """Every method's held-out torque RMS of every joint [N·m], limb after limb on one axis
    (one bar chart per method, side by side; NaN where a limb has no such figure)."""
    methods = list(dict.fromkeys(m for limb in analysis.limbs.values()
                                 for m, o in limb.methods.items() if o.holdout_rms is not None))
    for k, method in enumerate(methods):
        values = np.concatenate([
            np.asarray(limb.methods[method].holdout_rms, dtype=np.float64)
            if method in limb.methods and limb.methods[method].holdout_rms is not None
            else np.full(len(limb.limb.joints), np.nan)
            for limb in analysis.limbs.values()])
        x, width = side_by_side(values.shape[0], k, len(methods))
        rec.log(paths.holdout_rms(method),
                rr.BarChart(_bars(values), color=rgb(series_color(method)), abscissa=x,
                            widths=np.full(x.shape, width)),
                static=True)


def condition_line(limb: LimbAnalysis) -> str:
    """Markdown: the condition number of every solve of every method (E-B: base link first)."""
    parts = []
    for method, outcome in limb.methods.items():
        numbers = ", ".join(f"{c:.3g}" for c in outcome.result.condition_numbers)
        parts.append(f"{method} {numbers}")
    return "Condition numbers of the solves (E-B: one per step, base link first): " + \
        "; ".join(parts) + "."


def log_summary(rec: rr.RecordingStream, analysis: Analysis, extra_warnings: Sequence[str]) -> None:
    """The run's Markdown summary (inputs, options, results, warnings) and the held-out bar
    charts."""
    log_holdout(rec, analysis)
    text = markdown_summary(analysis, extra_warnings=extra_warnings)
    rec.log(paths.SUMMARY, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
