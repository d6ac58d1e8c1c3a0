"""What a motion promises: the base regressor's information, condition number and the standard
errors an unbiased estimator reaches under white torque-sensor noise (Cramér–Rao bound).

For rows W_b (M, n, n_b) sampled evenly from a motion that the analysis will see as N
identification samples, the information is ``F = (N / M) Σ_k W_kᵀ W_k / σ_τ²`` and the predicted
covariance ``F⁻¹`` (the bound of ``docs/noise-study.md``). It counts the torque sensor's noise
only: encoder and IMU noise enter the regressor (errors in variables), so the observed errors are
larger (``docs/excitation.md`` gives the ratio measured).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid.base_parameters import BaseParameters
from legid.excitation.nuisance import project_out

FloatArray = NDArray[np.float64]

#: The `realistic` sensor profile's torque noise (recorder/sensors.py) [N·m], 1σ.
REALISTIC_TORQUE_NOISE = 0.05
#: legid-analyze's default hold-out share: the predicted errors use the other part.
DEFAULT_HOLDOUT = 0.25


@dataclass(frozen=True)
class Prediction:
    """A motion's promise for one limb.

    Attributes:
        log_det: log det F (F the information matrix above, [1/SI²]).
        condition_number: σ_max / σ_min of the stacked rows W_b (unscaled, as the analysis'
            ``direct`` reports it); inf when rank deficient.
        standard_errors: (n_b,) predicted standard error of every base parameter [SI].
        true_values: (n_b,) the base parameters of the model's standard parameters [SI].
        kept_share: share of the identification samples the analysis is expected to keep
            (every joint moving, away from slow samples); the rows and N above are those.
        sensor_errors: (n_b,) predicted standard error of ``direct`` under every sensor's
            noise (``legid.excitation.noise``), or None when not computed.
    """

    log_det: float
    condition_number: float
    standard_errors: FloatArray
    true_values: FloatArray
    kept_share: float = 1.0
    sensor_errors: FloatArray | None = None

    def to_dict(self, base: BaseParameters) -> dict[str, Any]:
        """JSON-ready, with each base parameter's name and expression."""
        rows = []
        for i, (name, expr) in enumerate(zip(base.names, base.expressions(), strict=True)):
            rows.append({
                "name": name, "expression": expr, "true": float(self.true_values[i]),
                "standard_error": _finite(self.standard_errors[i]),
                "standard_error_all_sensors": (None if self.sensor_errors is None
                                               else _finite(self.sensor_errors[i])),
            })
        return {"log_det_information": _finite(self.log_det),
                "condition_number": _finite(self.condition_number),
                "kept_share": self.kept_share, "base_parameters": rows}


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def log_det_and_condition(W_b: FloatArray) -> tuple[float, float]:
    """log det(WᵀW / M) and cond(W) of rows W_b (M, n, n_b) (−inf / inf when singular)."""
    A = W_b.reshape(-1, W_b.shape[-1])
    s = np.linalg.svd(A, compute_uv=False)
    if s[-1] <= 0 or not np.all(np.isfinite(s)):
        return float("-inf"), float("inf")
    return float(2.0 * np.sum(np.log(s)) - s.size * np.log(W_b.shape[0])), float(s[0] / s[-1])


def predict(
    W_b: FloatArray,
    true_values: FloatArray,
    *,
    identification_samples: float,
    torque_noise: float = REALISTIC_TORQUE_NOISE,
    kept_share: float = 1.0,
    sensor_errors: FloatArray | None = None,
    nuisance: FloatArray | None = None,
) -> Prediction:
    """The prediction of rows W_b (M, n, n_b) standing for ``identification_samples`` samples.

    Args:
        W_b: base regressor rows sampled evenly over the motion (or one period of it).
        true_values: (n_b,) base parameter values [SI] (kept for relative errors).
        identification_samples: N, the samples the analysis identifies from.
        torque_noise: σ_τ [N·m], white, every joint.
        kept_share: recorded in the prediction (the rows are those kept already).
        nuisance: (M, n, 3) the accelerometer bias' columns J = ∂τ/∂f when the analysis
            estimates it: the log det, condition number and standard errors are then those of
            the θ block, rows projected off J (``nuisance``, the Schur complement).
    """
    M = W_b.shape[0]
    A = W_b.reshape(-1, W_b.shape[-1])
    if nuisance is not None:
        A, _ = project_out(A, nuisance.reshape(-1, 3))
        W_b = A.reshape(W_b.shape)
    log_det_m, cond = log_det_and_condition(W_b)
    scale = identification_samples / M / torque_noise**2
    n_b = A.shape[1]
    if not np.isfinite(log_det_m) or identification_samples <= 0:
        return Prediction(float("-inf"), cond if identification_samples > 0 else float("inf"),
                          np.full(n_b, np.inf), true_values, kept_share, sensor_errors)
    info = scale * (A.T @ A)
    cov = np.linalg.pinv(info, hermitian=True)
    log_det = log_det_m + n_b * np.log(identification_samples / torque_noise**2)
    return Prediction(log_det, cond, np.sqrt(np.clip(np.diag(cov), 0.0, None)), true_values,
                      kept_share, sensor_errors)
