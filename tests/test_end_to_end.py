"""End to end: `legid-record` writes a log, `legid-analyze` identifies it and writes JSON + .rrd.

The expected values come from the recording's own truth (the simulator's parameters).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from legid.cli import run
from legid.command_errors import EXIT_DATA

REQUIRED_METHOD_KEYS = {
    "estimates", "std_errors", "condition_numbers", "residual_rms", "holdout_rms",
}


@pytest.fixture(scope="module")
def hang_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("e2e") / "hang.mcap"
    cmd = [
        sys.executable, "-m", "recorder.cli", "--scenario", "hang", "--profile", "ideal",
        "--seed", "3", "--duration", "4", "--out", str(out),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    return out


def test_record_then_analyze_writes_the_documented_json_and_rrd(
    hang_log: Path, tmp_path: Path
) -> None:
    json_out = tmp_path / "out.json"
    code = run([str(hang_log), "--limb", "LF", "--json", str(json_out), "--quiet"])
    assert code == 0
    document = json.loads(json_out.read_text())
    assert document["schema_version"] == 2
    assert document["options"]["friction"] == ["fv", "fc"]
    assert document["options"]["friction_offset"] == "chosen per limb"
    limb = document["limbs"]["LF"]
    # A simulated log has no torque offset: the offset test leaves fo out.
    assert limb["friction"] == ["fv", "fc"]
    assert limb["friction_offset"]["included"] is False
    assert set(limb["friction_offset"]["joints"]) == {"LF_HAA", "LF_HFE", "LF_KFE", "LF_AFE"}
    assert limb["joints"] == ["LF_HAA", "LF_HFE", "LF_KFE", "LF_AFE"]
    parameters = limb["base_parameters"]
    assert len(parameters) == 32  # Table I: 24 inertial + 8 friction with the body fixed
    assert {p["link"] for p in parameters} == {1, 2, 3, 4}
    assert set(limb["methods"]) == {"direct", "eb", "eb_accfree", "direct_accfree"}
    for method in limb["methods"].values():
        assert set(method) >= REQUIRED_METHOD_KEYS
        assert len(method["estimates"]) == len(parameters)
        assert len(method["holdout_rms"]) == 4
    # Ideal sensors, the paper's 4 s experiment: the inverse-dynamics methods recover the
    # simulator's truth within the max(1 %, 1e-3) (met with a margin of ≥ 1.5× on the
    # shipped recording; a 3 s log misses the weakest parameter, b03, by 2×).
    truth = np.array([p["true"] for p in parameters])
    tolerance = np.maximum(0.01 * np.abs(truth), 1e-3)
    for name in ("direct", "eb"):
        error = np.abs(np.array(limb["methods"][name]["estimates"]) - truth)
        worst = int(np.argmax(error / tolerance))
        assert np.all(error <= tolerance), (name, parameters[worst], error[worst])
    rrd = json_out.with_suffix(".rrd")
    assert rrd.exists() and rrd.stat().st_size > 10_000


def test_analyze_refuses_a_file_that_is_not_a_log(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bogus = tmp_path / "notes.mcap"
    bogus.write_text("these are not the droids you are looking for\n")
    out = tmp_path / "out.json"
    assert run([str(bogus), "--json", str(out)]) == EXIT_DATA
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("legid-analyze: error: ")
    assert not out.exists() and not out.with_suffix(".rrd").exists()


def test_analyze_names_the_missing_topic(
    hang_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = run([str(hang_log), "--topic", "joints=/no/such/topic", "--quiet"])
    assert code == EXIT_DATA
    err = capsys.readouterr().err
    assert "/no/such/topic" in err and "/joint_states" in err


# [s] 1 s standing and a 1.5 s ramp, then about 9 swing phases per leg (0.14 s of each is kept
# as swing): a 4 s trot leaves 4 short ones, too few for the 36 base parameters of a moving-base
# limb (condition number 1.5e9, median error 12.5 % though every estimate lies within 1.7
# standard errors of the truth); 8 s gives 0.06-0.09 % on every leg (docs/contact-forces.md).
TROT_DURATION_S = 8


@pytest.fixture(scope="module")
def trot_and_params(hang_log: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("trot")
    params = folder / "hang.json"
    assert run([str(hang_log), "--json", str(params), "--no-rrd", "--quiet"]) == 0
    trot = folder / "trot.mcap"
    cmd = [
        sys.executable, "-m", "recorder.cli", "--scenario", "trot", "--profile", "ideal",
        "--duration", str(TROT_DURATION_S), "--seed", "1", "--out", str(trot),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    return trot, params


@pytest.mark.slow
def test_contact_forces_from_parameters_of_another_log(
    trot_and_params: tuple[Path, Path], tmp_path: Path
) -> None:
    trot, params = trot_and_params
    out = tmp_path / "trot.json"
    code = run([str(trot), "--params", str(params), "--json", str(out), "--quiet"])
    assert code == 0
    document = json.loads(out.read_text())
    # The .rrd beside the JSON has every foot's estimated force beside the truth (Fig. 5).
    entities = {
        chunk.entity_path.lstrip("/")
        for chunk in RrdReader(out.with_suffix(".rrd")).stream().collect().stream()
    }
    for foot in ("LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"):
        assert {f"contacts/{foot}/estimated", f"contacts/{foot}/true"} <= entities
    assert document["limbs"] == {}  # --params without --methods: no identification
    forces = document["contact_forces"]
    assert set(forces) == {"LF_FOOT", "RF_FOOT", "LH_FOOT", "RH_FOOT"}
    share = 136.68 * 9.80665 / 4
    for foot in forces.values():
        assert {"rms_error_vertical", "rms_error_3d", "truth_rms"} <= set(foot)
        # The target: vertical RMS error ≤ 5 % of the foot's share of the weight
        # (ideal sensors here; the benchmark measures realistic ones).
        assert foot["rms_error_vertical"] <= 0.05 * share


@pytest.mark.slow
def test_identification_from_the_swing_phases_of_a_walking_log(
    trot_and_params: tuple[Path, Path], tmp_path: Path
) -> None:
    trot, params = trot_and_params
    out = tmp_path / "swing.json"
    code = run([str(trot), "--params", str(params), "--identify-swing", "--limb", "LF",
                "--methods", "direct_accfree", "--json", str(out), "--no-rrd", "--quiet"])
    assert code == 0
    limb = json.loads(out.read_text())["limbs"]["LF"]
    truth = np.array([p["true"] for p in limb["base_parameters"]])
    estimate = np.array(limb["methods"]["direct_accfree"]["estimates"])
    # Ideal sensors: the discrete momentum form is exact for PyBullet's integrator, so the
    # swing phases alone (a moving, impacted body) give the truth; 1 % of the value or of 0.01
    # (parameters that are ~0) bounds the remaining filter error, measured at ≤ 0.1 %.
    relative = np.abs(estimate - truth) / np.maximum(np.abs(truth), 1e-2)
    assert np.median(relative) < 0.01


RECORDINGS = Path(__file__).resolve().parents[1] / "recordings"


def test_poor_held_out_prediction_is_reported_by_joint() -> None:
    from legid import AnalysisOptions, analyze
    from legid.limb_identification import POOR_HOLDOUT_FRACTION

    options = AnalysisOptions(limbs=("LF",), methods=("eb",))
    ideal = analyze(RECORDINGS / "paper16_hang.mcap", options)
    assert not [w for w in ideal.warnings if "poorly" in w]
    # 0.8 s of a realistic log to identify, 3.2 s to validate: some joint's torque must be
    # missed by more than the threshold, and exactly the joints that are must be named.
    short = AnalysisOptions(limbs=("LF",), methods=("eb",), holdout=0.8)
    noisy = analyze(RECORDINGS / "paper16_hang_realistic.mcap", short)
    limb = noisy.limbs["LF"]
    holdout, torque = limb.methods["eb"].holdout_rms, limb.torque_rms
    assert holdout is not None and torque is not None
    poor = [j for j, e, r in zip(limb.limb.joints, holdout, torque, strict=True)
            if e > POOR_HOLDOUT_FRACTION * r]
    assert poor
    warned = [w for w in noisy.warnings if "poorly" in w]
    assert len(warned) == 1
    assert [j for j in limb.limb.joints if f"{j} " in warned[0]] == poor


def test_the_same_log_gives_the_same_json(tmp_path: Path) -> None:
    log = RECORDINGS / "paper16_hang_realistic.mcap"
    outs = [tmp_path / "a.json", tmp_path / "b.json"]
    for out in outs:
        assert run([str(log), "--limb", "RH", "--json", str(out), "--no-rrd", "--quiet"]) == 0
    assert outs[0].read_bytes() == outs[1].read_bytes()
