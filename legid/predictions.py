"""Predicted joint torques of every method on the whole log (paper Figs. 3–4).

The methods solve on the identification part; validation and diagnostics need their torque
prediction ``τ̂ = W_b(q, q̇, q̈, ω, ω̇, f) · δ̂_b`` on every sample, the identification part and the
held-out part alike. An analysis run with ``AnalysisOptions(keep_predictions=True)`` (what
``legid-analyze`` does for ``--rrd`` and ``--report``) already carries them, made from the regressor
rows it evaluated anyway; otherwise :func:`predict_torques` evaluates the inverse-dynamics base
regressor once per limb in chunks (memory stays at one chunk of rows) and applies every method's
estimates, and the true base parameters when the log carries them. Both the ``.rrd`` writer
(:mod:`legid.diagnostics`) and the static report (:mod:`legid.plots`) read these arrays.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.analysis_types import require_whole_log
from legid.errors import IdentificationError
from legid.identification import predict
from legid.pipeline import (
    CHUNK_SAMPLES,
    TRUTH,
    Analysis,
    Conditioned,
    LimbAnalysis,
    base_motion,
)
from legid.regressors import LimbRegressor

FloatArray = NDArray[np.float64]

#: One colour per prediction series (sRGB hex), the same in the ``.rrd`` and the report.
SERIES_COLORS: dict[str, str] = {
    "direct": "#1f77b4",
    "eb": "#d62728",
    "eb_accfree": "#ff7f0e",
    "direct_accfree": "#2ca02c",
    TRUTH: "#9467bd",
}
FALLBACK_COLOR = "#7f7f7f"


def series_color(series: str) -> str:
    """Hex colour of a prediction series (:data:`FALLBACK_COLOR` for unknown methods)."""
    return SERIES_COLORS.get(series, FALLBACK_COLOR)


@dataclass(frozen=True)
class LimbPredictions:
    """Measured and predicted torques of one limb on the analysis clock.

    Attributes:
        limb: the limb's name.
        joints: (n,) its joint names, the column order of every array.
        t_s: (N,) sample times [s] (``analysis.signals.t_s``).
        measured: (N, n) filtered measured torque [N·m], the target the methods fitted.
        predicted: method name (and :data:`TRUTH` when known) -> (N, n) predicted torque [N·m].
        n_identification: the first ``n_identification`` samples are the identification part,
            the rest the held-out part.
    """

    limb: str
    joints: tuple[str, ...]
    t_s: FloatArray
    measured: FloatArray
    predicted: Mapping[str, FloatArray]
    n_identification: int

    def residual(self, method: str) -> FloatArray:
        """(N, n) measured − predicted torque [N·m] of ``method``."""
        return self.measured - self.predicted[method]

    def rms(self, method: str, part: str) -> FloatArray:
        """(n,) RMS residual [N·m] of ``method`` on ``part`` (``"identification"`` or
        ``"holdout"``); NaN for an empty part."""
        rows = self.part(part)
        r = self.residual(method)[rows]
        if r.shape[0] == 0:
            return np.full(len(self.joints), np.nan)
        return np.asarray(np.sqrt(np.mean(r**2, axis=0)))

    def part(self, part: str) -> slice:
        """Sample slice of ``"identification"`` or ``"holdout"``."""
        if part == "identification":
            return slice(0, self.n_identification)
        if part == "holdout":
            return slice(self.n_identification, self.measured.shape[0])
        raise ValueError(f"part must be 'identification' or 'holdout', got {part!r}")


def predict_torques(
    analysis: Analysis, *, chunk: int = CHUNK_SAMPLES, reuse: bool = True
) -> dict[str, LimbPredictions]:
    """Torques predicted by every method (and the truth) on every sample of every limb.

    Predictions use ``MethodResult.fitted_parameters`` (finite even when some base parameters
    are not identifiable), with the same model, friction, rotation and IMU options as the
    analysis.

    Args:
        analysis: what :func:`legid.pipeline.analyze` returned.
        chunk: samples per regressor evaluation (bounds memory to (chunk, n, p) floats).
        reuse: take ``LimbAnalysis.predictions`` where the analysis kept them (False: always
            evaluate the regressor again).
    Returns:
        limb name -> :class:`LimbPredictions`, in the analysis's limb order.
    """
    require_whole_log(analysis, "every-sample torque prediction")
    return {
        name: predict_limb(analysis, limb, chunk=chunk, reuse=reuse)
        for name, limb in analysis.limbs.items()
    }


def predict_limb(
    context: Analysis | Conditioned,
    limb: LimbAnalysis,
    *,
    chunk: int = CHUNK_SAMPLES,
    reuse: bool = True,
) -> LimbPredictions:
    """:func:`predict_torques` of one limb, from the analysis (or what it knew at
    conditioning: signals, model, options) and the limb's own result."""
    signals = context.signals
    columns = [signals.joint_names.index(j) for j in limb.limb.joints]
    predicted = limb.predictions if reuse and limb.predictions is not None else (
        _evaluate(context, limb, chunk)
    )
    return LimbPredictions(
        limb=limb.limb.name,
        joints=tuple(limb.limb.joints),
        t_s=signals.t_s,
        measured=np.ascontiguousarray(signals.tau[:, columns]),
        predicted=predicted,
        n_identification=context.n_identification,
    )


def _evaluate(
    context: Analysis | Conditioned, limb: LimbAnalysis, chunk: int
) -> dict[str, FloatArray]:
    """key -> (N, n) prediction of one limb, evaluating its regressor in chunks."""
    signals, options, model = context.signals, context.options, context.model
    name = limb.limb.name
    n_total = signals.t_s.shape[0]
    regressor = LimbRegressor(model, name, friction=options.friction,
                              rotation=options.rotation)
    if regressor.parameter_names != limb.base.standard_names:
        raise IdentificationError(
            f"limb {name}: expected the analysis's {len(limb.base.standard_names)} standard "
            f"parameters, the rebuilt regressor has {regressor.n_parameters} others; "
            "predict with the analysis's own options"
        )
    columns = [signals.joint_names.index(j) for j in limb.limb.joints]
    q, dq, ddq = (x[:, columns] for x in (signals.q, signals.dq, signals.ddq))
    base = base_motion(signals, options, slice(0, n_total), model)
    parameters: dict[str, FloatArray] = {
        method: outcome.result.fitted_parameters for method, outcome in limb.methods.items()
    }
    if limb.true_values is not None:
        parameters[TRUTH] = limb.true_values
    predicted = {key: np.empty((n_total, len(columns))) for key in parameters}
    for rows, W in regressor.iter_inverse_dynamics(q, dq, ddq, base, chunk=chunk):
        W_b = limb.base.reduce(W)
        for key, x in parameters.items():
            predicted[key][rows] = predict(W_b, x)
    return predicted


__all__ = [
    "SERIES_COLORS",
    "TRUTH",
    "LimbPredictions",
    "predict_limb",
    "predict_torques",
    "series_color",
]
