"""The accelerometer's constant bias estimated with each limb's parameters (``legid.accel_bias``).

Expected values come from the simulator: the bias the recorder drew (``legid.truth``'s
``imu_accel_bias``) and its true parameters; the column maps against rows accumulated anew.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from legid import AnalysisOptions, analyze
from legid.accel_bias import WideColumns
from legid.identification import LimbAccumulator
from legid.log_survey import identifiers, survey_log
from legid.schema import TRUTH_ACCEL_BIAS, TRUTH_METADATA_NAME
from legid.variant_solve import solve_wide
from recorder.config import ScenarioConfig

#: A realistic 20 s hang of paper16 (seed 5): long enough for b to be determined on LF.
REALISTIC_HANG_20S = ScenarioConfig(scenario="hang", profile="realistic", duration_s=20.0,
                                    seed=5)


@pytest.fixture(scope="module")
def hang20(recorded) -> Path:  # type: ignore[no-untyped-def]
    return recorded(REALISTIC_HANG_20S)


def drawn_bias(path: Path) -> np.ndarray:
    with open(path, "rb") as f:
        for record in make_reader(f).iter_metadata():
            if record.name == TRUTH_METADATA_NAME:
                return np.array(json.loads(record.metadata[TRUTH_ACCEL_BIAS]))
    raise AssertionError("no drawn bias in the log's truth")


def test_column_maps_equal_rows_accumulated_anew() -> None:
    """``transformed`` of an accumulator equals accumulating the mapped rows (factors up to
    row signs: compare RᵀR), batches and error Grams included."""
    rng = np.random.default_rng(0)
    N, n, p, m = 300, 3, 7, 4
    W, y = rng.normal(size=(N, n, p)), rng.normal(size=(N, n))
    E = rng.normal(size=(N, n, p, 2)) * 0.1
    mask = rng.random((N, n)) > 0.2
    T = rng.normal(size=(p, m))
    wide, narrow = LimbAccumulator(n, p, block_rows=50), LimbAccumulator(n, m, block_rows=50)
    wide.add(W, y, E, mask=mask)
    narrow.add(W @ T, y, np.einsum("knpe,pm->knme", E, T), mask=mask)
    mapped = wide.transformed(T)
    for a, b in ((mapped.batch_factors(), narrow.batch_factors()),):
        gram = np.einsum("...ij,...ik->...jk", a, a)
        np.testing.assert_allclose(gram, np.einsum("...ij,...ik->...jk", b, b), atol=1e-9)
    np.testing.assert_allclose(mapped.batch_error_grams(), narrow.batch_error_grams(),
                               atol=1e-10)
    np.testing.assert_array_equal(mapped.joint_rows, narrow.joint_rows)


def test_the_bias_drawn_by_the_recorder_is_found(hang20: Path) -> None:
    """b̂ within 3σ of the drawn bias on every axis, its σ well below the metadata's σ_b, and
    the base parameters' truth within 3σ (coverage ≥ 90 %) with smaller standard errors than
    the σ-shift propagation's."""
    truth_b = drawn_bias(hang20)
    runs = {mode: analyze(hang20, AnalysisOptions(limbs=("LF",), methods=("direct", "eb"),
                                                  accel_bias=mode)).limbs["LF"]
            for mode in ("auto", "off")}
    estimate = runs["auto"].accel_bias["inverse_dynamics"]
    assert estimate.estimated == 3
    assert estimate.sigma is not None and np.all(estimate.std < 0.5 * estimate.sigma)
    assert np.all(np.abs(estimate.value - truth_b) < 3 * estimate.std)
    assert runs["off"].accel_bias["inverse_dynamics"].estimated == 0
    truth = runs["auto"].true_values
    assert truth is not None
    for method in ("direct", "eb"):
        auto, off = (runs[m].methods[method].result for m in ("auto", "off"))
        z = (auto.estimates - truth) / auto.std_errors
        assert np.mean(np.abs(z) < 3) >= 0.9
        assert np.median(auto.std_errors / off.std_errors) < 0.9


def test_the_estimates_do_not_depend_on_the_linearization_point(hang20: Path) -> None:
    """θ_lin 25 % off the model's (a CAD-like prior) moves no estimate by more than a small
    fraction of its standard error: the Gauss–Newton step re-linearizes exactly."""
    log = survey_log(hang20, AnalysisOptions(limbs=("LF",), methods=("direct",)))
    ident = identifiers(log, keep_rows=False)[0]
    for block in log.blocks():
        ident.feed(block)
    assert ident.wide is not None
    base = ident.dynamics.base
    from legid.variant_solve import limb_prior

    theta = base.values(limb_prior(log.setup, ident.dynamics))
    scale = np.where(np.arange(theta.size) % 2, 1.25, 0.75)

    def solve(theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        results, bias, _ = solve_wide(ident.variants, ("direct",), base,
                                      WideColumns.of(base), mode="on", sigma=None,
                                      theta0=theta0)
        r = results["direct"]
        return r.estimates, r.std_errors, bias["inverse_dynamics"].value

    x0, s0, b0 = solve(theta)
    x1, _, b1 = solve(theta * scale)
    assert np.max(np.abs(x1 - x0) / s0) < 0.05
    assert np.max(np.abs(b1 - b0)) < 1e-4  # m/s², against σ_b ≈ 1e-2


def test_the_command_line_reports_the_bias_beside_not_among_the_parameters(
        realistic_hang: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from legid.cli import run

    out = tmp_path / "o.json"
    assert run([str(realistic_hang), "--limb", "LF", "--methods", "direct,eb", "--no-rrd",
                "--accel-bias", "on", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "inverse-dynamics rows: accelerometer bias (" in printed
    document = json.loads(out.read_text())
    limb = document["limbs"]["LF"]
    entry = limb["accelerometer_bias"]["inverse_dynamics"]
    assert entry["mode"] == "on" and entry["estimated_directions"] == 3
    assert len(entry["value_m_s2"]) == len(entry["std_m_s2"]) == 3
    assert document["options"]["accel_bias"] == "on"
    names = [p["name"] for p in limb["base_parameters"]]
    assert not any("accel_bias" in n for n in names)
    assert all(len(m["estimates"]) == len(names) for m in limb["methods"].values())
    assert run([str(realistic_hang), "--accel-bias", "maybe", "--no-rrd"]) == 2
    assert "--accel-bias" in capsys.readouterr().err


def test_the_settings_file_chooses_when_the_option_is_left_at_auto(tmp_path: Path) -> None:
    from legid.errors import OptionError
    from legid.setup import accel_bias_mode

    toml = tmp_path / "settings.toml"
    toml.write_text('[topics]\n[imu]\naccel_bias = "off"\n', encoding="utf-8")
    assert accel_bias_mode(AnalysisOptions(topics_file=str(toml))).accel_bias == "off"
    assert accel_bias_mode(AnalysisOptions(topics_file=str(toml), accel_bias="on")
                           ).accel_bias == "on"
    toml.write_text('[topics]\n[imu]\naccel_bias = "yes"\n', encoding="utf-8")
    with pytest.raises(OptionError, match=r"\[imu\] accel_bias must be one of auto, on, off"):
        accel_bias_mode(AnalysisOptions(topics_file=str(toml)))
