"""The limbs' accelerometer-bias estimates checked against each other (``accel_bias="auto"``).

Every limb of a robot sees the same IMU, so the biases b̂ the limbs estimate
(``legid.accel_bias``) must agree within their standard errors. When they do not, b̂ has
absorbed an error that is the same in every batch of rows (no residual-based standard error
sees it): on a 60-minute realistic paper16 hang recorded before the drives' torque noise, whose
motion repeated every 2 s to within an encoder step (one period's quantization error in every
batch), the four legs' b̂ differed by up to 40σ and direct's median |estimate − truth| / σ was
13 (``docs/results.md`` §2), where the σ-shift propagation gives 1.0–1.4.
:func:`disagreement` tests the agreement (χ² of every limb's b̂ about their weighted mean, each
limb's covariance, the limbs independent); when they disagree every limb is solved again with
the bias's σ propagated instead (``accel_bias="off"``), from the accumulators already filled,
and the analysis says so (:class:`Agreement`: the limbs wait for it once their identification
rows are in, before their held-out rows, ``legid.limb_parallel``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.special

from legid.accel_bias import BiasEstimate
from legid.options import AccelBiasMode

#: The agreement is rejected below this probability of a χ² as large for limbs that agree.
REJECT_BELOW = 1e-3


def disagreement(estimates: Iterable[BiasEstimate]) -> str | None:
    """Why the limbs' b̂ of one row form disagree, or None (they agree, or fewer than two
    limbs estimated b along all three axes, the only ones compared).

    Args:
        estimates: one per limb, the same row form.
    """
    full = [e for e in estimates if e.estimated == 3]
    if len(full) < 2:
        return None
    inverses = [np.linalg.pinv(e.covariance) for e in full]
    weight = np.sum(inverses, axis=0)
    pairs = list(zip(inverses, full, strict=True))
    mean = np.linalg.solve(weight, sum(w @ e.value for w, e in pairs))
    chi2 = float(sum((e.value - mean) @ w @ (e.value - mean) for w, e in pairs))
    dof = 3 * (len(full) - 1)
    p = float(scipy.special.chdtrc(dof, chi2))
    if p >= REJECT_BELOW:
        return None
    worst = max(float(np.max(np.abs(e.value - mean) / np.maximum(e.std, 1e-300))) for e in full)
    return (f"the {len(full)} limbs' accelerometer-bias estimates ({full[0].form} rows) disagree "
            f"(χ² {chi2:.0f} for {dof} degrees of freedom, up to {worst:.0f}σ from their mean): "
            "the bias absorbed an error of the model, so its σ is propagated instead "
            "(`accel_bias='off'`)")


@dataclass
class Agreement:
    """The limbs' b̂ compared once every limb is solved (``accel_bias="auto"``, two limbs or
    more): the mode they are all finished with, and why it changed (:attr:`reason`)."""

    reason: str | None = None

    def mode(self, estimates: Sequence[Mapping[str, BiasEstimate]]) -> AccelBiasMode:
        """``"off"`` when the limbs' b̂ (one mapping per limb: row form -> its estimate)
        disagree in some row form, else ``"auto"``."""
        for form in sorted({form for limb in estimates for form in limb}):
            self.reason = disagreement(limb[form] for limb in estimates if form in limb)
            if self.reason is not None:
                return "off"
        return "auto"


__all__ = ["REJECT_BELOW", "Agreement", "disagreement"]
