"""Predicted joint torques of every method on the whole log (paper Figs. 3–4).

The methods solve on the identification part; validation and diagnostics need their torque
prediction ``τ̂ = W_b(q, q̇, q̈, ω, ω̇, f) · δ̂_b`` on every sample, the identification part and the
held-out part alike. An analysis run with ``AnalysisOptions(keep_predictions=True)`` already
carries them, made from the regressor rows it evaluated anyway; otherwise
:func:`predict_torques` evaluates each limb's equations (``LimbAnalysis.dynamics.predict``) in
chunks. Both the ``.rrd`` writer (:mod:`legid.diagnostics`) and the static report
(:mod:`legid.report`) read these arrays.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from legid.analysis import TRUTH, Analysis, Conditioned, LimbAnalysis, Setup
from legid.blocks import Block
from legid.limb_dynamics import LimbDynamics, RowCache, chunks
from legid.options import CHUNK_SAMPLES

FloatArray = NDArray[np.float64]
Part = Literal["identification", "holdout"]
#: Local sample indices (K,) -> method -> (K, n) torque [N·m] of its estimated accelerometer bias.
BiasTorques = Callable[[NDArray[np.int64]], Mapping[str, FloatArray]]

#: One colour per prediction series (sRGB hex), the same in the ``.rrd`` and the report.
SERIES_COLORS: dict[str, str] = {
    "direct": "#1f77b4",
    "eb": "#d62728",
    "eb_accfree": "#ff7f0e",
    "direct_accfree": "#2ca02c",
    "consistent": "#8c564b",
    TRUTH: "#9467bd",
}
FALLBACK_COLOR = "#7f7f7f"
#: Largest store (bytes, per limb) of the base-regressor rows that the identification and the
#: validation evaluate anyway, kept so that every-sample predictions cost a matrix product
#: instead of a second regressor evaluation. Longer logs evaluate the regressor again.
PREDICTION_STORE_BYTES = 256 * 2**20


def series_color(series: str) -> str:
    """Hex colour of a prediction series (:data:`FALLBACK_COLOR` for unknown methods)."""
    return SERIES_COLORS.get(series, FALLBACK_COLOR)


@dataclass(frozen=True)
class LimbPredictions:
    """Measured and predicted torques of one limb on the analysis clock.

    Attributes:
        limb: the limb's name.
        joints: (n,) its joint names, the column order of every array.
        t_s: (N,) sample times [s].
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

    def rms(self, method: str, part: Part) -> FloatArray:
        """(n,) RMS residual [N·m] of ``method`` on ``part``; NaN for an empty part."""
        r = self.residual(method)[self.part(part)]
        if r.shape[0] == 0:
            return np.full(len(self.joints), np.nan)
        return np.asarray(np.sqrt(np.mean(r**2, axis=0)))

    def part(self, part: Part) -> slice:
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
    are not identifiable), with the limb's own equations.

    Args:
        analysis: what :func:`legid.analyze` returned (a whole log).
        chunk: samples per regressor evaluation (bounds memory to (chunk, n, p) floats).
        reuse: take ``LimbAnalysis.predictions`` where the analysis kept them (False: always
            evaluate the regressor again, without the accelerometer bias b̂ a method estimated:
            only the kept predictions take it out, as the held-out errors do).
    Returns:
        limb name -> :class:`LimbPredictions`, in the analysis's limb order.
    Raises:
        UsageError: the log was analyzed block by block.
    """
    inputs = analysis.whole("every-sample torque prediction")
    return {name: predict_limb(analysis.setup, inputs, limb, chunk=chunk, reuse=reuse)
            for name, limb in analysis.limbs.items()}


def predict_limb(setup: Setup, inputs: Conditioned, limb: LimbAnalysis, *,
                 chunk: int = CHUNK_SAMPLES, reuse: bool = True) -> LimbPredictions:
    """:func:`predict_torques` of one limb."""
    signals = inputs.signals
    predicted = limb.predictions if reuse and limb.predictions is not None else (
        limb.dynamics.predict(signals, limb.prediction_parameters(), chunk=chunk))
    return LimbPredictions(
        limb=limb.limb.name,
        joints=tuple(limb.limb.joints),
        t_s=signals.t_s,
        measured=np.ascontiguousarray(signals.tau[:, limb.dynamics.columns]),
        predicted=predicted,
        n_identification=setup.n_identification,
    )


def row_cache(setup: Setup, dynamics: LimbDynamics) -> RowCache | None:
    """A cache of the limb's base-regressor rows for every-sample predictions, when they fit in
    :data:`PREDICTION_STORE_BYTES` (None otherwise: the predictions evaluate them again)."""
    n, p = len(dynamics.columns), len(dynamics.base.names)
    if setup.n_samples * n * p * 8 > PREDICTION_STORE_BYTES:
        return None
    return RowCache(setup.n_samples, n, p)



def with_predictions(analysis: LimbAnalysis, block: Block, cache: RowCache | None,
                     bias: BiasTorques | None = None) -> LimbAnalysis:
    """The limb's analysis with every method's (and the truth's) prediction on every sample of
    a whole-log ``block``; ``bias`` gives, per method that estimated the accelerometer's bias,
    its share of the prediction at local samples (taken out, as the held-out errors do)."""
    predicted = analysis.dynamics.predict(block.signals, analysis.prediction_parameters(),
                                          cache=cache)
    if bias is not None:
        for rows in chunks(0, block.signals.t_s.shape[0]):
            for name, torque in bias(np.arange(rows.start, rows.stop)).items():
                predicted[name][rows] -= torque
    return dataclasses.replace(analysis, predictions=predicted)


__all__ = [
    "PREDICTION_STORE_BYTES",
    "SERIES_COLORS",
    "TRUTH",
    "LimbPredictions",
    "predict_limb",
    "predict_torques",
    "row_cache",
    "series_color",
    "with_predictions",
]
