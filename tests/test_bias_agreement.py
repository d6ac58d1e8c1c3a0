"""The limbs' accelerometer-bias estimates checked against each other (legid.bias_agreement)."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pytest

from legid.accel_bias import BiasEstimate
from legid.bias_agreement import disagreement
from legid.options import AccelBiasMode, StreamMode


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


FORCED = "the limbs' accelerometer-bias estimates disagree (forced)"
#: On the 12 s realistic hang LF and RF estimate b along all three axes (the two compared), LH
#: along two.
LIMBS = ("LF", "RF", "LH")


def test_limbs_that_agree_keep_their_estimates(realistic_hang: Path) -> None:
    """On a realistic 12 s hang the limbs' b̂ agree: each limb keeps its estimate, and that
    estimate moves direct's parameters away from the `accel_bias='off'` analysis's (so the
    equality below is not the same numbers twice)."""
    from legid import AnalysisOptions, analyze

    options = AnalysisOptions(limbs=LIMBS, methods=("direct",))
    kept = analyze(realistic_hang, options)
    off = analyze(realistic_hang, dataclasses.replace(options, accel_bias="off"))
    assert kept.options.accel_bias == "auto"
    assert not any("disagree" in w for w in kept.warnings)
    for name, limb in kept.limbs.items():
        bias = limb.accel_bias["inverse_dynamics"]
        assert bias.mode == "auto" and bias.estimated == (2 if name == "LH" else 3)
        a = limb.methods["direct"].result
        b = off.limbs[name].methods["direct"].result
        assert np.max(np.abs(a.estimates - b.estimates) / b.std_errors) > 1e-3


def _close(a: np.ndarray | None, b: np.ndarray | None) -> None:
    assert (a is None) == (b is None)
    if a is not None and b is not None:
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=0.0)


@pytest.mark.slow
@pytest.mark.parametrize("jobs", [1, 2], ids=["serial", "jobs2"])
@pytest.mark.parametrize("stream", ["off", "on"], ids=["whole", "streamed"])
def test_a_disagreement_gives_the_accel_bias_off_analysis(
        realistic_hang: Path, stream: StreamMode, jobs: int,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """When the limbs' b̂ disagree, every limb is solved again with ``accel_bias='off'`` from
    the accumulators already filled: estimates, standard errors, held-out errors, b's report
    and warnings are those of the analysis run with ``accel_bias='off'`` (which reads the log
    anew), whole or streamed (4096-sample blocks: the identification part ends inside one),
    serial or in two workers (the disagreement itself is forced here: a log that shows it takes
    an hour to record)."""
    import legid.bias_agreement as agreement
    from legid import AnalysisOptions, analyze

    options = AnalysisOptions(limbs=LIMBS, methods=("direct", "eb", "direct_accfree"),
                              stream=stream, block_samples=4096)
    off = analyze(realistic_hang, dataclasses.replace(options, accel_bias="off"), jobs=jobs)
    calls: list[list[BiasEstimate]] = []

    def forced(estimates: Iterable[BiasEstimate]) -> str:
        calls.append(list(estimates))
        return FORCED

    monkeypatch.setattr(agreement, "disagreement", forced)
    again = analyze(realistic_hang, options, jobs=jobs)
    # Asked once, on the first row form (sorted), with the three limbs' b̂ as solved by "auto".
    assert [[(e.form, e.mode) for e in c] for c in calls] == [[("acceleration_free", "auto")] * 3]
    assert again.streamed == (stream == "on") and again.n_samples > 2 * 4096
    assert again.options == off.options and again.options.accel_bias == "off"
    assert again.warnings == (FORCED, *off.warnings)
    assert list(again.limbs) == list(off.limbs) == ["LF", "RF", "LH"]
    for name, limb in off.limbs.items():
        other = again.limbs[name]
        assert other.warnings == limb.warnings and other.friction_offset == limb.friction_offset
        assert set(other.accel_bias) == set(limb.accel_bias) == {"inverse_dynamics",
                                                                 "acceleration_free"}
        for form, bias in limb.accel_bias.items():
            assert bias.mode == "off"
            np.testing.assert_equal(other.accel_bias[form].to_dict(), bias.to_dict())
        _close(other.torque_rms, limb.torque_rms)
        _close(other.torque_rms_all, limb.torque_rms_all)
        assert list(other.methods) == list(limb.methods) and len(limb.methods) == 3
        for method, outcome in limb.methods.items():
            a, b = outcome.result, other.methods[method].result
            _close(b.estimates, a.estimates)
            _close(b.std_errors, a.std_errors)
            _close(b.covariance, a.covariance)
            assert b.warnings == a.warnings
            assert outcome.holdout_rms is not None
            _close(other.methods[method].holdout_rms, outcome.holdout_rms)
            _close(other.methods[method].holdout_rms_all, outcome.holdout_rms_all)


@pytest.mark.parametrize("stream", ["off", "on"], ids=["whole", "streamed"])
def test_a_worker_error_at_the_bias_exchange_is_raised_here(
        realistic_hang: Path, stream: StreamMode, monkeypatch: pytest.MonkeyPatch) -> None:
    """A limb that fails once the limbs' b̂ are compared (in a forked worker, the other worker
    waiting) fails the analysis with its own message, whole or streamed."""
    from legid import AnalysisOptions, analyze
    from legid.errors import IdentificationError
    from legid.limb_identification import LimbIdentifier
    from legid.limb_parallel import can_fork

    if not can_fork():
        pytest.skip("limbs run in forked workers on Linux only")
    decide = LimbIdentifier.decide

    def failing(self: LimbIdentifier, mode: AccelBiasMode) -> None:
        if self.limb.name == "RF":
            raise IdentificationError("RF: deciding fails")
        decide(self, mode)

    monkeypatch.setattr(LimbIdentifier, "decide", failing)
    options = AnalysisOptions(limbs=("LF", "RF"), methods=("direct",), stream=stream,
                              block_samples=4096)
    with pytest.raises(IdentificationError, match="deciding fails"):
        analyze(realistic_hang, options, jobs=2)
