"""The result of one identification method on one limb, and torque prediction."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from legid.errors import IdentificationError

if TYPE_CHECKING:
    from legid.identification.standard import StandardEstimate

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class MethodResult:
    """Base-parameter estimates of one method on one limb, with their diagnostics.

    Attributes:
        method: ``"direct"``, ``"eb"``, ``"eb_accfree"``, ``"direct_accfree"``, ...
        names: (n_b,) base-parameter names, the order of every array.
        estimates: (n_b,) [SI]; NaN where the parameter is not identifiable.
        std_errors: (n_b,) autocorrelation-robust standard errors (delete-a-batch jackknife);
            NaN where not identifiable.
        covariance: (n_b, n_b) the matching covariance; NaN rows/columns where not identifiable.
        condition_numbers: condition number of the unweighted, unscaled matrix of every solve,
            as the paper reports them: one for direct, one per E-B step ordered by link
            1..n (base link first; the steps run n..1).
        residual_rms: (n,) per-joint RMS of ``y − W_b x`` over the identification rows.
        n_samples: N, samples (rows per joint).
        identifiable: (n_b,) False where the data cannot determine the parameter.
        warnings: what the reader must know (rank deficiency, weak excitation, deferrals).
        solved_condition_numbers: condition number of what was actually solved (weighted and
            column-scaled), same order as ``condition_numbers``; inf when rank deficient.
        iid_std_errors: (n_b,) standard errors assuming independent residuals (per-joint
            variance), shown beside ``std_errors`` to expose the autocorrelation.
        steps: names solved at each step, same order as ``condition_numbers``.
        fitted_parameters: (n_b,) finite minimum-norm solution, equal to ``estimates`` where
            identifiable; use it to predict torques.
        n_batches, batch_rows: the batches of the robust covariance (0 when it fell back to iid).
        standard: the standard parameters behind the estimates (``consistent``), or None.
    """

    method: str
    names: tuple[str, ...]
    estimates: FloatArray
    std_errors: FloatArray
    covariance: FloatArray
    condition_numbers: tuple[float, ...]
    residual_rms: FloatArray
    n_samples: int
    identifiable: BoolArray
    warnings: tuple[str, ...]
    solved_condition_numbers: tuple[float, ...]
    iid_std_errors: FloatArray
    steps: tuple[tuple[str, ...], ...]
    fitted_parameters: FloatArray
    n_batches: int
    batch_rows: int
    standard: StandardEstimate | None = None

    def to_dict(self) -> dict[str, object]:
        """JSON-ready content (non-finite numbers become None)."""

        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return {
            "method": self.method,
            "names": list(self.names),
            "estimates": [num(v) for v in self.estimates],
            "std_errors": [num(v) for v in self.std_errors],
            "iid_std_errors": [num(v) for v in self.iid_std_errors],
            "condition_numbers": [num(v) for v in self.condition_numbers],
            "solved_condition_numbers": [num(v) for v in self.solved_condition_numbers],
            "residual_rms": [num(v) for v in self.residual_rms],
            "n_samples": self.n_samples,
            "identifiable": [bool(v) for v in self.identifiable],
            "steps": [list(s) for s in self.steps],
            "n_batches": self.n_batches,
            "batch_rows": self.batch_rows,
            **({"standard": self.standard.to_dict()} if self.standard is not None else {}),
            "warnings": list(self.warnings),
        }


def predict(W_b: FloatArray, estimates: FloatArray) -> FloatArray:
    """Predicted targets (N, n) = ``W_b`` (N, n, n_b) · ``estimates`` (n_b,).

    NaN estimates (unidentifiable parameters) give NaN predictions; pass
    ``MethodResult.fitted_parameters`` to predict with a rank-deficient fit.
    """
    W = np.asarray(W_b, dtype=np.float64)
    x = np.asarray(estimates, dtype=np.float64)
    if W.ndim != 3 or x.shape != (W.shape[2],):
        raise IdentificationError(
            f"expected W_b (N, n, n_b) and estimates (n_b,), got {W.shape} and {x.shape}; "
            "use the regressor of the limb the estimates belong to"
        )
    return np.asarray(W @ x)
