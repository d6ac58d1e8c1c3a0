"""What ``legid-excite`` prints and writes: per limb, the criterion, the condition number and
the predicted standard error of every base parameter, for the design and for the motions it is
compared with (the recorder's Table II / multisine, and the design's random start)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from legid.excitation.plan import Excitation
from legid.excitation.prediction import Prediction

_EXPRESSION_WIDTH = 44


def summary(design: Excitation, before: Mapping[str, Mapping[str, Prediction]],
            seconds: float, urdf: str) -> dict[str, Any]:
    """The JSON record written beside the trajectory."""
    out = design.describe()
    out["urdf"] = urdf
    out["optimization_seconds"] = seconds
    for name, limb in out["limbs"].items():
        limb["references"] = {label: preds[name].to_dict(design.limbs[name].base)
                              for label, preds in before.items() if name in preds}
    return out


def _sigma(p: Prediction) -> np.ndarray:
    """σ under every sensor when predicted, else the torque-noise bound."""
    return p.standard_errors if p.sensor_errors is None else p.sensor_errors


def _kind(p: Prediction) -> str:
    return "CRB " if p.sensor_errors is None else "σ "


def _fmt(x: float) -> str:
    return f"{x:.3g}" if np.isfinite(x) else "–"


def report_lines(design: Excitation, before: Mapping[str, Mapping[str, Prediction]],
                 seconds: float) -> list[str]:
    """The terminal report."""
    s = design.settings
    lines = [
        f"excitation: {s.criterion}, {s.harmonics} harmonics of {s.used_frequency_hz:.4g} Hz "
        f"({s.periods} periods in {s.duration_s:g} s), optimized in {seconds:.1f} s",
        f"predicted standard errors of direct on the samples legid-analyze keeps (every joint "
        f"moving) of the first {1 - s.holdout:.0%}: σ under the realistic sensors (torque "
        f"noise {s.torque_noise:g} N·m, 19-bit encoders, the IMU's noise and residual biases; "
        "errors in variables through the filter), and the Cramér–Rao bound of the torque "
        "noise alone (CRB)",
    ]
    for name, limb in design.limbs.items():
        columns: dict[str, Prediction] = {label: preds[name] for label, preds in before.items()
                                          if name in preds}
        columns["start"] = limb.start_prediction
        columns["optimized"] = limb.prediction
        labels = list(columns)
        width = max(10, *(len(label) for label in labels))
        d = limb.design
        lines += [
            "",
            f"limb {name}: {limb.base.rank} base parameters; {d.starts} start(s), "
            f"{d.iterations} iterations, {d.seconds:.1f} s"
            + (", cut by the time budget" if d.stopped_by_budget else "")
            + (f", amplitudes ×{d.shrink:.3f} to keep the limits" if d.shrink < 1 else ""),
            f"{'':{_EXPRESSION_WIDTH + 16}}" + "".join(f"{label:>{width + 2}}"
                                                      for label in labels),
            f"{'log det information':{_EXPRESSION_WIDTH + 16}}"
            + "".join(f"{_fmt(p.log_det):>{width + 2}}" for p in columns.values()),
            f"{'condition number':{_EXPRESSION_WIDTH + 16}}"
            + "".join(f"{_fmt(p.condition_number):>{width + 2}}" for p in columns.values()),
            f"{'samples kept by the analysis':{_EXPRESSION_WIDTH + 16}}"
            + "".join(f"{p.kept_share:>{width + 2}.0%}" for p in columns.values()),
            f"{'median σ (CRB)':{_EXPRESSION_WIDTH + 16}}"
            + "".join(f"{_fmt(float(np.median(p.standard_errors))):>{width + 2}}"
                      for p in columns.values()),
            f"{'base parameter':{_EXPRESSION_WIDTH + 4}}{'true':>12}"
            + "".join(f"{_kind(columns[label]) + label:>{width + 2}}" for label in labels),
        ]
        for i, (bname, expr) in enumerate(zip(limb.base.names, limb.base.expressions(),
                                              strict=True)):
            text = f"{bname} {expr}"
            if len(text) > _EXPRESSION_WIDTH + 2:
                text = text[:_EXPRESSION_WIDTH - 1] + "…"
            lines.append(f"{text:{_EXPRESSION_WIDTH + 4}}{limb.prediction.true_values[i]:>12.4g}"
                         + "".join(f"{_fmt(_sigma(p)[i]):>{width + 2}}"
                                   for p in columns.values()))
    return lines
