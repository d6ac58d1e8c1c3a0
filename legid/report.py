"""What ``legid-analyze`` shows and saves: the terminal summary and the JSON document.

The JSON layout is documented in ``docs/json-output.md``; bump :data:`SCHEMA_VERSION` on any
change that is not an addition.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from legid import __version__
from legid.errors import UsageError
from legid.pipeline import Analysis, LimbAnalysis

if TYPE_CHECKING:
    from legid.contact_forces import FootForces

SCHEMA_VERSION = 1
EXPRESSION_WIDTH = 44


def to_document(
    analysis: Analysis, *, contact_forces: Mapping[str, FootForces] | None = None
) -> dict[str, Any]:
    """The JSON-ready document of an analysis (see ``docs/json-output.md``), with the foot
    contact-force errors of :func:`legid.contact_forces.estimate_contact_forces` if given."""
    rec = analysis.recording
    meta = dict(rec.metadata)
    options = analysis.options
    n = analysis.n_samples
    return {
        "schema_version": SCHEMA_VERSION,
        "legid_version": __version__,
        "source": Path(analysis.source).name,
        "recording": {
            "robot": meta.get("robot"),
            "scenario": meta.get("scenario"),
            "sensor_profile": meta.get("sensor_profile"),
            "seed": meta.get("seed"),
            "joints": list(rec.joints.names),
            "has_imu": rec.imu is not None,
            "has_truth": rec.truth is not None,
        },
        "options": {
            "methods": list(options.methods),
            "filter": options.filter,
            "holdout": options.holdout,
            "rotation": options.rotation,
            "use_imu": options.use_imu,
            "friction": _friction_terms(analysis),
            "window_s": options.window_s,
            "min_speed": options.min_speed,
            "velocity": options.velocity,
            "encoder_resolution": options.encoder_resolution,
            "imu_bias_std": list(options.imu_bias_std) if options.imu_bias_std else None,
        },
        "filters": {
            "joints": analysis.signals.settings.to_dict(),
            "imu": None if analysis.signals.imu_settings is None
            else analysis.signals.imu_settings.to_dict(),
        },
        "signals": {
            "n_samples": int(n),
            "n_identification": int(analysis.n_identification),
            "n_holdout": int(n - analysis.n_identification),
            "duration_s": float(analysis.duration_s),
            "encoder_step_rad": dict(analysis.encoder_step),
            "streamed_blocks_of": options.block_samples if analysis.streamed else None,
        },
        "limbs": {name: _limb_document(limb) for name, limb in analysis.limbs.items()},
        **({"contact_forces": {foot: f.summary() for foot, f in contact_forces.items()}}
           if contact_forces else {}),
        "warnings": list(analysis.warnings),
    }


def _friction_terms(analysis: Analysis) -> list[str]:
    friction = analysis.options.friction
    names = ("viscous", "coulomb", "offset", "armature")
    return [name for name in names if getattr(friction, name)]


def _floats(values: np.ndarray | Sequence[float] | None) -> list[float | None] | None:
    if values is None:
        return None
    return [None if not math.isfinite(float(v)) else float(v) for v in np.asarray(values).ravel()]


def _limb_document(limb: LimbAnalysis) -> dict[str, Any]:
    base = limb.base
    expressions = base.expressions()
    truth = limb.true_values
    parameters = [
        {
            "name": base.names[i],
            "expression": expressions[i],
            "link": int(base.link[i]),
            "leading": base.standard_names[int(base.independent[i])],
            "true": None if truth is None else float(truth[i]),
        }
        for i in range(len(base.names))
    ]
    methods: dict[str, Any] = {}
    for name, outcome in limb.methods.items():
        result = outcome.result
        entry: dict[str, Any] = {
            "estimates": _floats(result.estimates),
            "std_errors": _floats(result.std_errors),
            "condition_numbers": _floats(result.condition_numbers),
            "residual_rms": _floats(result.residual_rms),
            "holdout_rms": _floats(outcome.holdout_rms),
            "identifiable": [bool(x) for x in np.asarray(result.identifiable)],
            "warnings": list(result.warnings),
        }
        if truth is not None:
            error = np.asarray(result.estimates) - truth
            entry["abs_error"] = _floats(error)
        if outcome.holdout_rms is not None and limb.torque_rms is not None:
            entry["holdout_relative"] = _floats(outcome.holdout_rms / limb.torque_rms)
        methods[name] = entry
    return {
        "joints": list(limb.limb.joints),
        "links": list(limb.limb.links),
        "base_parameters": parameters,
        "unidentifiable": list(base.unidentifiable),
        "torque_rms_holdout": _floats(limb.torque_rms),
        "methods": methods,
    }


def write_json(document: dict[str, Any], path: str | os.PathLike[str], *, force: bool) -> None:
    """Write ``document`` to ``path`` atomically; refuse an existing file unless ``force``."""
    write_text_atomic(json.dumps(document, indent=2) + "\n", path, force=force)


def write_text_atomic(text: str, path: str | os.PathLike[str], *, force: bool) -> None:
    """Write ``text`` through a temporary file and a rename, so no half-written file remains."""
    target = Path(path)
    if target.exists() and not force:
        raise UsageError(f"{target} exists: choose another path or pass --force to overwrite it")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs are ordinary files
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# --- terminal ------------------------------------------------------------------------------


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
    meta = analysis.recording.metadata
    lines.append(
        f"legid {__version__}: {Path(analysis.source).name}"
        + (f" (robot {meta['robot']}, scenario {meta.get('scenario', '?')},"
           f" sensors {meta.get('sensor_profile', '?')})" if "robot" in meta else "")
    )
    split = (
        f"{analysis.n_identification} identified, {n - analysis.n_identification} held out"
        if analysis.options.methods else "no identification"
    )
    streamed = (f" (streamed in blocks of {analysis.options.block_samples})"
                if analysis.streamed else "")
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
