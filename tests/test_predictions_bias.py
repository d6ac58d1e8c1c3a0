"""The every-sample predictions (``.rrd``, report) take the estimated accelerometer bias out, as
the held-out errors do: the residual the viewer shows is the one the JSON reports."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def test_kept_predictions_match_the_held_out_errors(realistic_hang: Path) -> None:
    from legid import AnalysisOptions, analyze
    from legid.predictions import predict_torques

    options = AnalysisOptions(limbs=("LF", "RF"), methods=("direct",), keep_predictions=True)
    analysis = analyze(realistic_hang, options)
    predictions = predict_torques(analysis)
    held_out = slice(analysis.setup.n_identification, None)
    for name, limb in analysis.limbs.items():
        assert limb.accel_bias["inverse_dynamics"].estimated == 3  # b̂ is in direct's rows
        outcome = limb.methods["direct"]
        assert outcome.holdout_rms_all is not None
        shown = predictions[name].rms("direct", "holdout")
        np.testing.assert_allclose(shown, outcome.holdout_rms_all, rtol=1e-9)
        # without b̂ taken out the prediction differs: the comparison above can fail
        plain = limb.dynamics.predict(analysis.whole("test").signals,
                                      {"direct": outcome.result.fitted_parameters})["direct"]
        measured = predictions[name].measured
        plain_rms = np.sqrt(np.mean((measured[held_out] - plain[held_out]) ** 2, axis=0))
        assert np.max(np.abs(plain_rms / outcome.holdout_rms_all - 1.0)) > 1e-4
