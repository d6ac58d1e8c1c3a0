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
    """One limb's truth and estimates per method, condition numbers (log10), held-out RMS
    (bar charts) and its Markdown parameter table."""
    if limb.true_values is not None:
        rec.log(paths.parameters(name, TRUTH),
                rr.BarChart(_bars(limb.true_values), color=rgb(series_color(TRUTH))),
                static=True)
    holdout = [m for m, o in limb.methods.items() if o.holdout_rms is not None]
    for method, outcome in limb.methods.items():
        result = outcome.result
        rec.log(paths.parameters(name, method),
                rr.BarChart(_bars(result.estimates), color=rgb(series_color(method))),
                static=True)
        rec.log(paths.conditioning(name, method),
                rr.BarChart(np.log10(np.asarray(result.condition_numbers, dtype=np.float64)),
                            color=rgb(series_color(method))),
                static=True)
        if outcome.holdout_rms is not None:
            x, width = side_by_side(len(outcome.holdout_rms), holdout.index(method),
                                    len(holdout))
            rec.log(paths.holdout_rms(name, method),
                    rr.BarChart(_bars(outcome.holdout_rms), color=rgb(series_color(method)),
                                abscissa=x, widths=np.full(x.shape, width)),
                    static=True)
    rec.log(paths.parameter_table(name),
            rr.TextDocument(parameter_table(limb), media_type=rr.MediaType.MARKDOWN),
            static=True)


def log_summary(rec: rr.RecordingStream, analysis: Analysis, extra_warnings: Sequence[str]) -> None:
    """The run's Markdown summary (inputs, options, results, warnings)."""
    text = markdown_summary(analysis, extra_warnings=extra_warnings)
    rec.log(paths.SUMMARY, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
