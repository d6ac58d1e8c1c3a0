"""A Markdown summary of an analysis: inputs, options, results tables, warnings.

Shared by the ``.rrd`` (:mod:`legid.diagnostics`, shown in a text view) and the static report
(:mod:`legid.report`, the head of ``report.md``). Numbers are printed with 4 significant
digits (standard errors and percentages with 2; display only); units are in the column headers
or, for the base parameters, in their own column.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from legid.analysis import Analysis, LimbAnalysis
from legid.labels import base_units, decoupling, significant
from legid.options import MethodName


def markdown_summary(
    analysis: Analysis, *, heading_level: int = 1, extra_warnings: Sequence[str] = ()
) -> str:
    """The whole summary: run facts, per-limb results and base-parameter tables, warnings
    (the analysis's, then ``extra_warnings`` from the writer of the summary)."""
    h = "#" * heading_level
    parts = [f"{h} legid analysis of `{Path(analysis.source).name}`", run_table(analysis)]
    if analysis.limbs:
        parts.append(f"{h}# Results per limb and method")
        parts.append(results_table(analysis))
    for name, limb in analysis.limbs.items():
        parts.append(f"{h}# Base parameters of {name}")
        parts.append(parameter_table(limb))
    parts.append(f"{h}# Warnings")
    warnings = [*analysis.warnings, *extra_warnings]
    parts.append("\n".join(f"- {w}" for w in warnings) if warnings else "none")
    return "\n\n".join(parts) + "\n"


def run_table(analysis: Analysis) -> str:
    """Inputs and options as a two-column table."""
    setup, opt = analysis.setup, analysis.options
    log = setup.log
    meta = log.metadata
    n, duration = analysis.n_samples, analysis.duration_s
    settings = setup.settings
    filt = settings.describe()
    if settings.bandwidth_hz:
        filt += f", bandwidth {settings.bandwidth_hz:.3g} Hz"
    friction = opt.friction.terms
    rows = [
        ("log", f"`{analysis.source}`"),
        ("robot / scenario / profile / seed", " / ".join(
            meta.get(k, "?") for k in ("robot", "scenario", "sensor_profile", "seed"))),
        ("samples", f"{n} at {setup.rate_hz:.5g} Hz ({duration:.4g} s): " + (
            f"{analysis.n_identification} identification, "
            f"{n - analysis.n_identification} held out" if analysis.limbs else
            "no identification (contact forces from `params`)")),
        ("IMU", f"`{setup.imu_frame_id}`" if setup.imu_frame_id else "none (body assumed fixed)"),
        ("decoupling", decoupling(setup)),
        ("filter", filt),
        ("friction terms", (", ".join(friction) or "none")
         + (" (+ fo on a limb whose torques show an offset)" if opt.friction.choose_offset
            else "")),
        ("encoder errors in variables", _encoder_text(analysis)),
        ("methods", ", ".join(opt.methods) or "none"),
        ("truth in the log", "yes" if log.truth is not None else "no"),
        ("contacts in the log", ", ".join(log.contacts) or "none"),
    ]
    return _table(("run", "value"), rows)


def results_table(analysis: Analysis) -> str:
    """Per limb and method: condition numbers, residual and held-out torque RMS, truth error."""
    header = ("limb", "method", "base params", "max cond", "residual RMS [N·m]",
              "held-out RMS [N·m]", "held-out / torque RMS [%]", "max |est − true|/σ")
    rows: list[Sequence[str]] = []
    for name, limb in analysis.limbs.items():
        for method, outcome in limb.methods.items():
            r = outcome.result
            rel = "-"
            if outcome.holdout_rms is not None and limb.torque_rms is not None:
                rel = significant(100.0 * float(np.max(outcome.holdout_rms / limb.torque_rms)),
                                  2)
            rows.append((
                name, method, str(len(r.names)),
                _num(max(r.condition_numbers, default=math.nan)),
                _num(float(np.max(r.residual_rms))),
                _num(float(np.max(outcome.holdout_rms))) if outcome.holdout_rms is not None
                else "-",
                rel,
                _num(max_sigma_error(limb, method)),
            ))
    return _table(header, rows) + (
        "\n\nRMS values are the largest over the limb's joints; σ is the method's own standard "
        "error. Condition numbers are those of the unscaled least-squares matrices (one for "
        "direct, the largest E-B step)."
    )


def parameter_table(limb: LimbAnalysis) -> str:
    """Each base parameter: link, unit, expression, truth, and every method's estimate ± σ, the
    one closest to the truth in bold."""
    methods = list(limb.methods)
    header = ("name", "link", "unit", "expression", "true", *methods)
    expressions = limb.base.expressions()
    units = base_units(limb.base)
    truth = limb.true_values
    rows: list[Sequence[str]] = []
    for i, name in enumerate(limb.base.names):
        estimates = []
        errors = [abs(float(limb.methods[m].result.estimates[i] - truth[i]))
                  for m in methods] if truth is not None else []
        best = int(np.argmin(errors)) if errors else -1
        for k, method in enumerate(methods):
            r = limb.methods[method].result
            cell = (f"{significant(float(r.estimates[i]))} ± "
                    f"{significant(float(r.std_errors[i]), 2)}")
            estimates.append(f"**{cell}**" if k == best else cell)
        rows.append((name, str(int(limb.base.link[i])), units[i], f"`{expressions[i]}`",
                     significant(float(truth[i])) if truth is not None else "-", *estimates))
    note = "\n\nBold: the estimate closest to the truth." if truth is not None and methods else ""
    return _table(header, rows) + note


def _encoder_text(analysis: Analysis) -> str:
    steps = sorted(set(analysis.setup.encoder_step.values()))
    if not steps:
        return "not corrected (positions not on a grid, or `encoder_resolution` 0)"
    shown = ", ".join(f"{s:.3g}" for s in steps[:3]) + (" …" if len(steps) > 3 else "")
    return f"direct corrected for an encoder step of {shown} rad"


def max_sigma_error(limb: LimbAnalysis, method: MethodName) -> float:
    """Largest |estimate − truth| / σ over the identifiable base parameters (NaN without truth)."""
    if limb.true_values is None:
        return math.nan
    r = limb.methods[method].result
    ok = r.identifiable & np.isfinite(r.std_errors) & (r.std_errors > 0)
    if not ok.any():
        return math.nan
    return float(np.max(np.abs(r.estimates[ok] - limb.true_values[ok]) / r.std_errors[ok]))


def _num(value: float) -> str:
    if not math.isfinite(value):
        return "-"
    return f"{value:.4g}"


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    lines = [line(header), "|" + "|".join("---" for _ in header) + "|"]
    lines += [line(r) for r in rows]
    return "\n".join(lines)


__all__ = ["markdown_summary", "max_sigma_error", "parameter_table", "results_table", "run_table"]
