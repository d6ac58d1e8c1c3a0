"""The limbs' accelerometer-bias estimates checked against each other (legid.bias_agreement)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from legid.accel_bias import BiasEstimate
from legid.bias_agreement import disagreement


def _estimate(value: np.ndarray, covariance: np.ndarray, estimated: int = 3) -> BiasEstimate:
    return BiasEstimate("auto", "inverse_dynamics", estimated, value, covariance, 0.0098,
                        np.sqrt(np.linalg.eigvalsh(covariance)), "estimated")


def _covariances(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    out = []
    for _ in range(n):
        a = rng.normal(size=(3, 3)) * 1e-3
        out.append(a @ a.T + np.eye(3) * 1e-7)
    return out


def test_limbs_that_see_one_bias_agree() -> None:
    """Four limbs' b̂ drawn about one bias with their own covariances: accepted in 100 of 100
    draws' worth of a 1e-3 test (a false rejection would be rare: none expected here)."""
    rng = np.random.default_rng(7)
    bias = np.array([0.0046, 0.0094, -0.0090])
    rejected = 0
    for _ in range(100):
        covs = _covariances(rng, 4)
        ests = [_estimate(rng.multivariate_normal(bias, c), c) for c in covs]
        rejected += disagreement(ests) is not None
    assert rejected <= 1


def test_one_limb_off_by_many_sigma_is_rejected() -> None:
    rng = np.random.default_rng(3)
    bias = np.array([0.0046, 0.0094, -0.0090])
    covs = _covariances(rng, 4)
    ests = [_estimate(rng.multivariate_normal(bias, c), c) for c in covs]
    shifted = ests[0].value + 10 * np.sqrt(np.diag(covs[0]))
    ests[0] = _estimate(shifted, covs[0])
    reason = disagreement(ests)
    assert reason is not None
    assert "disagree" in reason and "accel_bias='off'" in reason


def test_nothing_to_compare() -> None:
    """A single limb, or limbs that estimated b along fewer than three axes: no test."""
    c = np.eye(3) * 1e-6
    assert disagreement([_estimate(np.zeros(3), c)]) is None
    assert disagreement([_estimate(np.zeros(3), c, 2), _estimate(np.ones(3), c, 2)]) is None


def test_a_disagreement_analyzes_the_log_again_with_the_sigma_propagated(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """When the limbs' b̂ disagree, ``analyze`` answers with ``accel_bias='off'`` and says why
    (the disagreement itself is forced here: a log that shows it takes an hour to record)."""
    import legid.bias_agreement as agreement
    from legid import AnalysisOptions, analyze

    log = Path(__file__).parent.parent / "recordings" / "paper16_hang_realistic.mcap"
    options = AnalysisOptions(limbs=("LF", "RF"), methods=("direct",))
    kept = analyze(log, options)
    assert all(L.accel_bias["inverse_dynamics"].mode == "auto" for L in kept.limbs.values())
    assert not any("disagree" in w for w in kept.warnings)
    monkeypatch.setattr(agreement, "disagreement",
                        lambda estimates: "the limbs' accelerometer-bias estimates disagree")
    again = analyze(log, options)
    assert again.warnings[0] == "the limbs' accelerometer-bias estimates disagree"
    assert all(L.accel_bias["inverse_dynamics"].mode == "off" for L in again.limbs.values())
    off = analyze(log, dataclasses.replace(options, accel_bias="off"))
    for name, limb in again.limbs.items():
        np.testing.assert_array_equal(limb.methods["direct"].result.estimates,
                                      off.limbs[name].methods["direct"].result.estimates)
