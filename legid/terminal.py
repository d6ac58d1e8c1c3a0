"""What ``legid-analyze`` prints: the header, a Table III per limb (units, the estimate closest
to the truth marked), condition numbers, held-out errors and the foot contact-force errors.

Tables fit ``width`` characters (the terminal's, see :func:`terminal_width`): expressions are
clipped and the methods split into several parts when they do not fit; ``wide`` prints every
expression whole and every method side by side.
"""

from __future__ import annotations

import math
import shutil
import textwrap
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from legid import __version__
from legid.analysis import Analysis, LimbAnalysis, Setup
from legid.labels import base_units, decoupling, percent, significant
from legid.options import MethodName
from legid.text_table import Column, render

if TYPE_CHECKING:
    from legid.contact_forces import FootForces

#: Width when the output is not a terminal and ``COLUMNS`` is unset.
FALLBACK_WIDTH = 100
BOLD = ("\x1b[1m", "\x1b[0m")


def terminal_width() -> int:
    """The terminal's width in characters (``COLUMNS`` when set, else the terminal's, else
    :data:`FALLBACK_WIDTH`)."""
    return shutil.get_terminal_size((FALLBACK_WIDTH, 24)).columns


def format_start(source: str) -> str:
    """The first line, printed before any work."""
    return f"legid {__version__}: {Path(source).name}"


def _wrap(text: str, width: int | None, indent: str = "  ") -> str:
    return text if width is None else "\n".join(
        textwrap.wrap(text, width, subsequent_indent=indent, break_on_hyphens=False))


def format_setup(setup: Setup, *, identified: bool = True, width: int | None = None) -> str:
    """What the analysis fixed: the robot, the samples and their split, the filter, the
    decoupling (as used: a log without IMU says so); wrapped to ``width`` when given."""
    meta = setup.log.metadata
    robot = (f"robot {meta['robot']}, scenario {meta.get('scenario', '?')}, "
             f"sensors {meta.get('sensor_profile', '?')}; " if "robot" in meta else "")
    n = setup.n_samples
    split = (f"{setup.n_identification} identified, {n - setup.n_identification} held out"
             if identified and setup.options.methods else "no identification")
    streamed = (f" (streamed in blocks of {setup.block_samples})"
                if setup.block_samples is not None else "")
    return _wrap(f"{robot}{n} samples{streamed}, {split}; filter {setup.options.filter}; "
                 f"decoupling {decoupling(setup)}", width)


def format_limb(limb: LimbAnalysis, *, width: int | None = None, wide: bool = False,
                color: bool = False) -> str:
    """One limb: its base parameters (expression, unit, truth, every method's estimate ± σ),
    condition numbers and held-out errors; fitting ``width`` unless ``wide``."""
    fit = None if wide else (width or terminal_width())
    bold = BOLD if color else ("", "")
    base, methods, truth = limb.base, list(limb.methods), limb.true_values
    lines = [_wrap(f"limb {limb.limb.name}: joints {', '.join(limb.limb.joints)}; "
                   f"{len(base.names)} base parameters{_unidentifiable(limb)}", fit)]
    lines += [_wrap(f"  {form.replace('_', '-')} rows: {bias.describe()}", fit, "    ")
              for form, bias in limb.accel_bias.items()]
    best: list[int | None] = [None] * len(base.names)
    if truth is not None and methods:
        for i in range(len(base.names)):
            errors = [abs(float(limb.methods[m].result.estimates[i]) - float(truth[i]))
                      for m in methods]
            best[i] = int(np.argmin(errors))
    keys = [Column("param", list(base.names), right=False),
            Column("link", [str(int(k)) for k in base.link]),
            Column("unit", list(base_units(base)), right=False)]
    if truth is not None:
        keys.append(Column("true", [significant(float(v)) for v in truth]))
    groups = []
    for k, m in enumerate(methods):
        result = limb.methods[m].result
        marked = frozenset(i for i, b in enumerate(best) if b == k)
        cells = [f"{significant(float(e))} ±{significant(float(s), 2)}"
                 + ("" if color else "*" if i in marked else " ")
                 for i, (e, s) in enumerate(zip(result.estimates, result.std_errors,
                                                 strict=True))]
        groups.append(Column(f"{m} ± σ", cells, emphasized=marked))
    flexible = Column("expression", list(base.expressions()), right=False)
    lines += render(keys, groups, flexible=flexible, width=fit, bold=bold)
    if truth is not None and methods:
        lines.append("  (" + ("bold" if color else "*") + ": closest to the truth)")
    if methods:
        lines.append("  condition numbers:")
        lines += [f"    {m:15} " + ", ".join(f"{c:.4g}" for c in
                                            limb.methods[m].result.condition_numbers)
                  for m in methods]
    if limb.joint_moving_fraction is not None:
        shares = ", ".join(f"{j} {100 * s:.0f}%" for j, s in
                           zip(limb.limb.joints, limb.joint_moving_fraction, strict=True))
        lines.append(_wrap(f"  samples used per joint (its own moving samples): {shares}",
                           fit, "    "))
    lines += [_wrap(line, fit, "      ") for line in _standard_lines(limb)]
    lines += _holdout_lines(limb, methods, fit)
    return "\n".join(lines)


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


def _unidentifiable(limb: LimbAnalysis) -> str:
    lost = limb.base.unidentifiable
    if not lost:
        return ""
    if len(lost) <= 6:
        return f"; not identifiable: {', '.join(lost)}"
    return f"; {len(lost)} standard parameters enter no base parameter"


def _holdout_lines(limb: LimbAnalysis, methods: list[MethodName], width: int | None
                   ) -> list[str]:
    out = []
    for every, title in ((False, "held-out torque RMS error [N·m] (% of the joint's torque "
                          "RMS), moving samples:"),
                         (True, "the same over every held-out sample:")):
        rms = limb.torque_rms_all if every else limb.torque_rms

        def hold_of(m: MethodName, every: bool = every) -> NDArray[np.float64] | None:
            outcome = limb.methods[m]
            return outcome.holdout_rms_all if every else outcome.holdout_rms

        shown = [m for m in methods if hold_of(m) is not None]
        if rms is None or not shown:
            continue
        keys = [Column("joint", list(limb.limb.joints), right=False),
                Column("torque RMS", [significant(float(r)) for r in rms])]
        groups = []
        for m in shown:
            hold = hold_of(m)
            assert hold is not None
            groups.append(Column(m, [
                f"{significant(float(h), 2)} ({percent(100.0 * h / r if r > 0 else math.nan)})"
                for h, r in zip(hold, rms, strict=True)]))
        out += [_wrap(f"  {title}", width, "    "), *render(keys, groups, width=width)]
    return out


def format_contacts(contact_forces: Mapping[str, FootForces]) -> str:
    """The foot contact forces' RMS errors against the truth [N]."""
    first = next(iter(contact_forces.values()))
    lines = [
        f"foot contact forces from the identified dynamics (low-pass {first.cutoff_hz:g} Hz), "
        "RMS error against the truth [N]:",
        f"  {'foot':12} {'vertical':>9} {'3-D':>9} {'stance':>9} {'swing':>9} {'truth RMS':>10}",
    ]
    for foot, forces in contact_forces.items():
        all_, stance, swing = (forces.errors(p) for p in ("all", "stance", "swing"))

        def cell(x: float | None, w: int = 9) -> str:
            return ("-" if x is None else f"{x:.2f}").rjust(w)

        lines.append(
            f"  {foot:12} {cell(all_['rms_error_vertical'])} {cell(all_['rms_error_3d'])} "
            f"{cell(stance['rms_error_vertical'])} {cell(swing['rms_error_vertical'])} "
            f"{cell(all_['truth_rms'], 10)}"
        )
    return "\n".join(lines)


def format_warnings(warnings: tuple[str, ...]) -> str:
    """The warnings, one per line ("" when none)."""
    return "\n".join(["warnings:", *(f"  - {w}" for w in warnings)]) if warnings else ""


def format_summary(
    analysis: Analysis,
    *,
    color: bool = False,
    contact_forces: Mapping[str, FootForces] | None = None,
    width: int | None = None,
    wide: bool = False,
) -> str:
    """Everything at once: the header, every limb, the contact forces, the warnings."""
    parts = [format_start(analysis.source), format_setup(analysis.setup)]
    text = "\n".join(parts)
    blocks = [format_limb(limb, width=width, wide=wide, color=color)
              for limb in analysis.limbs.values()]
    if contact_forces:
        blocks.append(format_contacts(contact_forces))
    if analysis.warnings:
        blocks.append(format_warnings(analysis.warnings))
    return "\n\n".join([text, *blocks])


__all__ = [
    "format_contacts",
    "format_limb",
    "format_setup",
    "format_start",
    "format_summary",
    "format_warnings",
    "terminal_width",
]
