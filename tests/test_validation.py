"""Validation on a separate log (``--params``), held-out figures over every sample, and the
sample selection's relaxation (issue 14 items 1, 3, 4)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from legid import AnalysisOptions, analyze
from legid.command import OutputRequest, analyze_log
from legid.io import read_recording
from legid.sample_selection import moving_samples, relaxed_level, usable_samples
from legid.signals import condition
from recorder.scenarios import ScenarioConfig

#: Ideal logs: the simulator's torque is exact and the identified parameters are the truth to
#: ~1e-4 (docs/results.md), so another log's torques are predicted within a small fraction.
IDEAL_VALIDATION_FRACTION = 0.01


def test_relaxed_level_is_the_strictest_that_keeps_enough() -> None:
    assert relaxed_level({"margin": 40, "moving": 90, "every": 100}, 100) == "margin"
    assert relaxed_level({"margin": 29, "moving": 90, "every": 100}, 100) == "moving"
    assert relaxed_level({"margin": 0, "moving": 29, "every": 100}, 100) == "every"


def test_levels_drop_the_margin_then_the_speed(short_hang: Path) -> None:
    signals = condition(read_recording(short_hang))
    columns = list(range(4))
    options = AnalysisOptions()
    masks = {level: usable_samples(signals, columns, limb="LF", options=options,
                                   rate_hz=signals.rate_hz, level=level)
             for level in ("margin", "moving", "every")}
    assert masks["every"].all()
    slow = np.abs(signals.dq[:, columns]) < options.min_speed  # per joint
    np.testing.assert_array_equal(masks["moving"], ~slow)
    assert not (masks["margin"] & ~masks["moving"]).any()  # a subset
    margin = int(np.ceil(signals.settings.support_s() * signals.rate_hz))
    np.testing.assert_array_equal(
        masks["margin"], moving_samples(signals.dq[:, columns], min_speed=options.min_speed,
                                        margin=margin))
    # Per joint levels: each column follows its own.
    mixed = usable_samples(signals, columns, limb="LF", options=options,
                           rate_hz=signals.rate_hz, level=("margin", "moving", "every", "margin"))
    for s, level in enumerate(("margin", "moving", "every", "margin")):
        np.testing.assert_array_equal(mixed[:, s], masks[level][:, s])


def test_holdout_over_every_sample_equals_the_every_sample_prediction(short_hang: Path
                                                                     ) -> None:
    """``holdout_rms_all`` is the RMS over every held-out sample of measured − predicted, as
    the every-sample predictions (another code path) give it."""
    analysis = analyze(short_hang, AnalysisOptions(keep_predictions=True))
    signals = analysis.whole("test").signals
    held = slice(analysis.n_identification, analysis.n_samples)
    for limb in analysis.limbs.values():
        assert limb.predictions is not None and limb.torque_rms_all is not None
        columns = [signals.joint_names.index(j) for j in limb.limb.joints]
        tau = signals.tau[held][:, columns]
        np.testing.assert_allclose(limb.torque_rms_all, np.sqrt(np.mean(tau**2, axis=0)),
                                   rtol=1e-12)
        for method, outcome in limb.methods.items():
            error = tau - limb.predictions[method][held]
            assert outcome.holdout_rms_all is not None
            np.testing.assert_allclose(outcome.holdout_rms_all,
                                       np.sqrt(np.mean(error**2, axis=0)), rtol=1e-9)


def test_params_validate_on_another_log(recorded: Any, tmp_path: Path) -> None:
    ident = recorded(ScenarioConfig(scenario="hang", duration_s=2.0, seed=3))
    # The same Table II motion, a second longer: its last third was not identified on.
    valid = recorded(ScenarioConfig(scenario="hang", duration_s=3.0, seed=3))
    params = tmp_path / "ident.json"
    analyze_log(ident, AnalysisOptions(holdout=0.0),
                OutputRequest(json=str(params)))
    out = tmp_path / "valid.json"
    result = analyze_log(valid, AnalysisOptions(methods=()),
                         OutputRequest(json=str(out), params=str(params)))
    assert result.validation is not None
    document = json.loads(out.read_text())
    assert set(document["limbs"]) == {"LF", "RF", "LH", "RH"}
    for limb, entry in document["limbs"].items():
        for method in ("direct", "eb", "eb_accfree", "direct_accfree"):
            v = entry["validation"][method]
            assert set(v) >= {"joints", "torque_rms", "error_rms", "error_rms_moving"}
            assert len(v["joints"]) == 4 and v["joints"][0].startswith(limb)
            torque, error = np.array(v["torque_rms"]), np.array(v["error_rms_moving"])
            assert np.all(error < IDEAL_VALIDATION_FRACTION * torque), (limb, method)
            assert np.all(np.array(v["error_rms"]) >= 0)
