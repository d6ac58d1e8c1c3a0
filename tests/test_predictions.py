"""Torque predictions on the whole log agree with physics and with the analysis's own fit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legid import AnalysisOptions, analyze
from legid.analysis import Analysis
from legid.predictions import TRUTH, predict_torques

#: Median |τ − τ̂| relative to the torque RMS. The residual of the truth on filtered signals is
#: differentiation error (≈1e-4 of the RMS away from velocity reversals, where Coulomb stiction
#: is outside the model); 1% separates that from any wrong column or parameter order (≥ 10%).
MEDIAN_REL_TOL = 0.01


@pytest.fixture(scope="module")
def analysis(short_hang: Path) -> Analysis:
    return analyze(short_hang, AnalysisOptions(limbs=("LF",), methods=("direct", "eb")))


def test_shapes_and_parts(analysis: Analysis) -> None:
    pred = predict_torques(analysis, chunk=97)  # chunks that do not divide N
    lf = pred["LF"]
    n = analysis.inputs.signals.t_s.shape[0]
    assert set(lf.predicted) == {"direct", "eb", TRUTH}
    for values in lf.predicted.values():
        assert values.shape == (n, 4) and np.isfinite(values).all()
    assert lf.part("identification") == slice(0, analysis.n_identification)
    assert lf.rms("direct", "holdout").shape == (4,)


def test_truth_and_direct_fit_reproduce_the_simulated_torque(analysis: Analysis) -> None:
    lf = predict_torques(analysis)["LF"]
    scale = np.sqrt(np.mean(lf.measured**2, axis=0))
    for series in (TRUTH, "direct"):
        median = np.median(np.abs(lf.residual(series)), axis=0)
        assert (median < MEDIAN_REL_TOL * scale).all(), (series, median / scale)


def test_chunking_does_not_change_the_result(analysis: Analysis) -> None:
    a = predict_torques(analysis, chunk=64)["LF"].predicted["direct"]
    b = predict_torques(analysis, chunk=100_000)["LF"].predicted["direct"]
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)



@pytest.mark.parametrize("methods", [("direct", "eb"), ("eb_accfree",)])
def test_kept_predictions_equal_a_fresh_evaluation(
    short_hang: Path, methods: tuple[str, ...]
) -> None:
    """The rows the analysis stored (identification and held-out parts) give the same torques
    as evaluating the regressor again; with acc-free methods only nothing is stored for the
    identification part and the analysis evaluates it itself."""
    kept = analyze(short_hang, AnalysisOptions(limbs=("LF",), methods=methods,
                                               keep_predictions=True))
    assert kept.limbs["LF"].predictions is not None
    again = predict_torques(kept, reuse=False)["LF"]
    reused = predict_torques(kept)["LF"]
    assert set(reused.predicted) == {*methods, TRUTH}
    for key, values in again.predicted.items():
        np.testing.assert_allclose(reused.predicted[key], values, rtol=0, atol=1e-9)


def test_predictions_are_not_kept_unless_asked(analysis: Analysis) -> None:
    assert analysis.limbs["LF"].predictions is None
