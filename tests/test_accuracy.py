"""Accuracy of the identification against the simulator's truth (issue 5; figures in
``docs/results.md``, measured by ``benchmarks/bench_accuracy.py``).

Each test records a short log with ``recorder.scenarios.record`` into a temporary folder and
analyzes it with ``legid.pipeline.analyze``. Expected values are the recording's true parameters
(``legid.truth``, written by the simulator from the URDF it simulated), never an output of the
analysis itself.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import Recorder

from legid import AnalysisOptions, analyze
from legid.analysis import LimbAnalysis
from recorder.scenarios import ScenarioConfig

#: The issue's tolerance: every base parameter within max(1 % relative, 1e-3 absolute). On the
#: ideal 4 s Table II hang the worst parameter of LF sits at 0.014 (direct) and 0.074 (E-B) of
#: it (docs/results.md §1), so the tolerance itself is used, without slack.
REL_TOL = 0.01
ABS_TOL = 1e-3
#: Held-out torque RMS error bound, relative to each joint's torque RMS: the issue's target.
#: Over 20 seeds of 20 s realistic hang logs with the Kalman filter the worst joint (LF_HAA) has
#: a median of 1.77 % (direct) / 1.81 % (E-B) and a worst of 1.83 % / 1.96 % (docs/results.md
#: §2): the seed-to-seed spread is ~0.1 %, so 3 % holds for any seed with a wide margin.
HOLDOUT_BOUND = 0.03
#: Ideal 4 s shake: the decoupled held-out torque error is 0.01–0.5 % of each joint's torque RMS;
#: ignoring the IMU leaves the body's 0.05 rad / 0.03 m motion out of the model and costs
#: 68–580 % (measured; 20 s logs in docs/results.md §3). The test asks for a 10× separation per
#: joint, more than 10× inside the measured one.
ABLATION_FACTOR = 10.0


def _lf(path: Path, **options: object) -> LimbAnalysis:
    result = analyze(path, AnalysisOptions(limbs=("LF",), **options))  # type: ignore[arg-type]
    return result.limbs["LF"]


@pytest.fixture(scope="module")
def logs(recorded: Recorder) -> dict[str, Path]:
    configs = {
        "ideal_hang": ScenarioConfig(scenario="hang", profile="ideal", duration_s=4.0),
        "realistic_hang": ScenarioConfig(scenario="hang", profile="realistic", seed=11,
                                         duration_s=20.0),
        "ideal_shake": ScenarioConfig(scenario="shake", profile="ideal", duration_s=4.0),
    }
    return {name: recorded(config) for name, config in configs.items()}


@pytest.mark.parametrize("method", ["direct", "eb"])
def test_ideal_hang_recovers_every_base_parameter(logs: dict[str, Path], method: str) -> None:
    limb = _lf(logs["ideal_hang"], methods=(method,))
    assert limb.true_values is not None
    true = limb.true_values
    estimate = limb.methods[method].result.estimates
    tolerance = np.maximum(REL_TOL * np.abs(true), ABS_TOL)
    misses = [
        f"{name} ({expr}): {est:.6g} vs {t:.6g}"
        for name, expr, est, t, tol in zip(
            limb.base.names, limb.base.expressions(), estimate, true, tolerance, strict=True
        )
        if not abs(est - t) <= tol
    ]
    assert not misses, misses
    # The Coulomb coefficients (the paper misses every one of them) are among the 32: check
    # they are there, one per joint, with the recorder's fc = 1 N·m.
    fc = [i for i, e in enumerate(limb.base.expressions()) if e.endswith(".fc") and " " not in e]
    assert len(fc) == 4
    np.testing.assert_allclose(estimate[fc], 1.0, atol=ABS_TOL)


def test_realistic_hang_predicts_held_out_torques(logs: dict[str, Path]) -> None:
    limb = _lf(logs["realistic_hang"], methods=("direct", "eb"), filter="kalman")
    assert limb.torque_rms is not None
    for method, outcome in limb.methods.items():
        assert outcome.holdout_rms is not None
        ratio = outcome.holdout_rms / limb.torque_rms
        assert np.all(ratio <= HOLDOUT_BOUND), (method, ratio)


def test_shake_needs_the_imu(logs: dict[str, Path]) -> None:
    decoupled = _lf(logs["ideal_shake"], methods=("direct",))
    blind = _lf(logs["ideal_shake"], methods=("direct",), use_imu=False)
    assert decoupled.torque_rms is not None and blind.torque_rms is not None
    good = decoupled.methods["direct"].holdout_rms
    bad = blind.methods["direct"].holdout_rms
    assert good is not None and bad is not None
    assert np.all(bad / blind.torque_rms >= ABLATION_FACTOR * good / decoupled.torque_rms)
