"""What ``legid-analyze`` prints: a Table III per limb, condition numbers, held-out errors and
the foot contact-force errors."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from legid import __version__
from legid.analysis import Analysis, LimbAnalysis

if TYPE_CHECKING:
    from legid.contact_forces import FootForces

EXPRESSION_WIDTH = 44


def _fmt(value: float | None, width: int = 9) -> str:
    if value is None or not math.isfinite(value):
        return "-".rjust(width)
    if value != 0 and (abs(value) >= 1e4 or abs(value) < 1e-3):
        return f"{value:.2e}".rjust(width)
    return f"{value:.4f}".rjust(width)


def _clip(text: str, width: int) -> str:
    return text if len(text) <= width else text[: width - 1] + "…"


def format_summary(
    analysis: Analysis,
    *,
    color: bool = False,
    contact_forces: Mapping[str, FootForces] | None = None,
) -> str:
    """The text a person reads at a glance: per limb, a Table III, conditions, held-out errors,
    and the foot contact-force errors when given."""
    lines: list[str] = []
    n = analysis.n_samples
    meta = analysis.setup.log.metadata
    lines.append(
        f"legid {__version__}: {Path(analysis.source).name}"
        + (f" (robot {meta['robot']}, scenario {meta.get('scenario', '?')},"
           f" sensors {meta.get('sensor_profile', '?')})" if "robot" in meta else "")
    )
    split = (
        f"{analysis.n_identification} identified, {n - analysis.n_identification} held out"
        if analysis.options.methods else "no identification"
    )
    blocks = analysis.setup.block_samples
    streamed = f" (streamed in blocks of {blocks})" if blocks is not None else ""
    lines.append(
        f"{n} samples{streamed}, {split}; filter {analysis.options.filter}; "
        f"decoupling {'IMU' if analysis.options.use_imu else 'none (body fixed)'}"
        f"{'' if analysis.options.rotation else ', no rotation'}"
    )
    for limb in analysis.limbs.values():
        lines.append("")
        lines.extend(_limb_lines(limb, color=color))
    if contact_forces:
        lines.append("")
        lines.extend(_contact_lines(contact_forces))
    if analysis.warnings:
        lines.append("")
        lines.append("warnings:")
        lines.extend(f"  - {w}" for w in analysis.warnings)
    return "\n".join(lines)


def _contact_lines(contact_forces: Mapping[str, FootForces]) -> list[str]:
    first = next(iter(contact_forces.values()))
    lines = [
        f"foot contact forces from the identified dynamics (low-pass {first.cutoff_hz:g} Hz), "
        "RMS error against the truth [N]:",
        f"  {'foot':12} {'vertical':>9} {'3-D':>9} {'stance':>9} {'swing':>9} {'truth RMS':>10}",
    ]
    for foot, forces in contact_forces.items():
        all_, stance, swing = (forces.errors(p) for p in ("all", "stance", "swing"))

        def cell(x: float | None) -> str:
            return "-".rjust(9) if x is None else f"{x:9.2f}"

        lines.append(
            f"  {foot:12} {cell(all_['rms_error_vertical'])} {cell(all_['rms_error_3d'])} "
            f"{cell(stance['rms_error_vertical'])} {cell(swing['rms_error_vertical'])} "
            f"{cell(all_['truth_rms']):>10}"
        )
    return lines


def _limb_lines(limb: LimbAnalysis, *, color: bool) -> list[str]:
    base = limb.base
    methods = list(limb.methods)
    truth = limb.true_values
    lines = [
        f"limb {limb.limb.name}: joints {', '.join(limb.limb.joints)}; "
        f"{len(base.names)} base parameters"
        + (f"; not identifiable: {', '.join(base.unidentifiable)}" if base.unidentifiable
           and len(base.unidentifiable) <= 6 else
           f"; {len(base.unidentifiable)} standard parameters enter no base parameter"
           if base.unidentifiable else "")
    ]
    header = f"  {'param':6} {'link':>4}  {'expression':{EXPRESSION_WIDTH}} {'true':>9}"
    for m in methods:
        header += f"  {m:>19} "
    lines.append(header)
    expressions = base.expressions()
    bold, reset = ("\x1b[1m", "\x1b[0m") if color else ("", "")
    for i, name in enumerate(base.names):
        expression = _clip(expressions[i], EXPRESSION_WIDTH).ljust(EXPRESSION_WIDTH)
        true_cell = _fmt(None if truth is None else float(truth[i]))
        row = f"  {name:6} {int(base.link[i]):>4}  {expression} {true_cell}"
        best = None
        if truth is not None and methods:
            errors = [abs(float(limb.methods[m].result.estimates[i]) - truth[i]) for m in methods]
            best = int(np.argmin(errors))
        for k, m in enumerate(methods):
            result = limb.methods[m].result
            cell = f"{_fmt(float(result.estimates[i]))} ±{_fmt(float(result.std_errors[i]), 8)}"
            if best == k and color:
                cell = f"{bold}{cell}{reset} "
            else:
                cell += "*" if best == k else " "
            row += f"  {cell}"
        lines.append(row)
    if truth is not None and not color:
        lines.append("  (* closest to the truth)")
    lines.append("  condition numbers:")
    for m in methods:
        conds = ", ".join(f"{c:.4g}" for c in limb.methods[m].result.condition_numbers)
        lines.append(f"    {m:15} {conds}")
    lines.extend(_standard_lines(limb))
    if limb.torque_rms is not None:
        lines.append("  held-out torque RMS error [N·m] (% of the joint's torque RMS):")
        for j, joint in enumerate(limb.limb.joints):
            row = f"    {joint:15} torque RMS {limb.torque_rms[j]:8.3f}"
            for m in methods:
                hold = limb.methods[m].holdout_rms
                if hold is None:
                    continue
                pct = 100.0 * hold[j] / limb.torque_rms[j] if limb.torque_rms[j] > 0 else math.nan
                row += f"  {m} {hold[j]:.4f} ({pct:.2f}%)"
            lines.append(row)
    return lines


def _standard_lines(limb: LimbAnalysis) -> list[str]:
    """The methods with standard parameters (``consistent``): consistency, weight, masses."""
    lines: list[str] = []
    for m, outcome in limb.methods.items():
        standard = outcome.result.standard
        if standard is None:
            continue
        bodies = standard.bodies
        margin = min(b.triangle_margin for b in bodies)
        lines.append(
            f"  {m}: {sum(b.consistent for b in bodies)}/{len(bodies)} bodies physically "
            f"consistent (smallest triangle margin {margin:.3g}); prior weight "
            f"{standard.weight.weight:.3g} ({standard.weight.rule})")
        index = {n: i for i, n in enumerate(standard.names)}
        masses = [f"{b.name} {standard.values[index[b.name + '.m']]:.4g}"
                  f" (prior {standard.prior[index[b.name + '.m']]:.4g})" for b in bodies]
        lines.append(f"    masses [kg]: {', '.join(masses)}")
    return lines


__all__ = ["format_summary"]
