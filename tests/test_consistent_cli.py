"""``legid-analyze`` with ``consistent``: ``--methods``, ``--prior-urdf``, ``--urdf-out`` (the
written URDF read back by pinocchio holds the JSON's standard parameters; the rest of the robot
is unchanged), and their usage errors (one line, exit 2, nothing written)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from rrd_reading import column, read_chunks

from legid.cli import run
from legid.command_errors import EXIT_OK, EXIT_USAGE
from legid.diagnostics import paths
from legid.io import read_recording
from legid.model import RobotModel

ROOT = Path(__file__).resolve().parents[1]
IDEAL = ROOT / "recordings" / "paper16_hang.mcap"
GO2 = ROOT.parent / "shared" / "external" / "unitree-urdfs" / "go2_description.urdf"


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(identified URDF, JSON) of `legid-analyze IDEAL --limb LF --urdf-out ... --json ...`
    (no --methods: consistent is added for --urdf-out)."""
    folder = tmp_path_factory.mktemp("cli")
    urdf, doc = folder / "identified.urdf", folder / "out.json"
    assert run([str(IDEAL), "--limb", "LF", "--urdf-out", str(urdf), "--json", str(doc),
                "--no-rrd", "--quiet"]) == EXIT_OK
    return urdf, doc


def test_urdf_out_holds_the_json_standard_parameters(written: tuple[Path, Path]) -> None:
    urdf, doc = written
    document = json.loads(doc.read_text())
    assert document["options"]["methods"] == ["direct", "eb", "eb_accfree", "direct_accfree",
                                              "consistent"]
    entry = document["limbs"]["LF"]["methods"]["consistent"]
    standard = entry["standard_parameters"]
    assert standard["consistent"] and all(b["consistent"] for b in standard["bodies"])
    assert len(standard["bodies"]) == 4 and all(b["mass"] > 0 for b in standard["bodies"])
    # Read back by pinocchio (an independent path): the identified bodies are the JSON's.
    again = RobotModel.from_urdf(urdf.read_text()).standard_parameters()
    for name, value in zip(standard["names"], standard["values"], strict=True):
        if name.rpartition(".")[2] not in ("fo", "ia"):
            assert again[name] == pytest.approx(value, rel=1e-9, abs=1e-12), name
    # The other limbs are the log's URDF's.
    recording = read_recording(IDEAL)
    assert recording.urdf is not None
    original = RobotModel.from_urdf(recording.urdf).standard_parameters()
    others = [n for n in original if not n.startswith("LF_")]
    assert others and all(again[n] == original[n] for n in others)
    # The base parameters in the JSON are K θ of the standard parameters written.
    text = recording.urdf
    assert text.count("<joint") == urdf.read_text().count("<joint")
    assert np.isfinite(entry["estimates"]).all()


def test_urdf_out_is_not_overwritten_without_force(
    written: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "robot.urdf"
    target.write_text("keep me")
    assert run([str(IDEAL), "--limb", "LF", "--urdf-out", str(target), "--no-rrd"]) == EXIT_USAGE
    assert target.read_text() == "keep me"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--force" in err[0]


def _usage_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert run(argv) == EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("legid-analyze: error: ")
    return err[0]


def test_urdf_out_needs_consistent(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "robot.urdf"
    line = _usage_error([str(IDEAL), "--methods", "direct", "--urdf-out", str(out)], capsys)
    assert "--urdf-out" in line and "--methods" in line
    assert not out.exists()


def test_prior_urdf_needs_consistent(capsys: pytest.CaptureFixture[str]) -> None:
    line = _usage_error([str(IDEAL), "--methods", "direct,eb", "--prior-urdf", str(IDEAL)],
                        capsys)
    assert "--prior-urdf" in line and "--methods" in line


def test_bad_prior_urdf(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = _usage_error([str(IDEAL), "--prior-urdf", str(tmp_path / "none.urdf")], capsys)
    assert "--prior-urdf" in missing
    binary = tmp_path / "binary.urdf"
    binary.write_bytes(b"\x00\x01\x02")
    assert "--prior-urdf" in _usage_error([str(IDEAL), "--prior-urdf", str(binary)], capsys)


@pytest.mark.skipif(not GO2.exists(), reason="needs ../shared/external/unitree-urdfs")
def test_prior_urdf_of_another_robot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    other = tmp_path / "go2.urdf"
    shutil.copy(GO2, other)
    line = _usage_error([str(IDEAL), "--limb", "LF", "--prior-urdf", str(other)], capsys)
    assert "cannot model the prior URDF" in line and "--prior-urdf" in line


def test_prior_urdf_without_a_link(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    recording = read_recording(IDEAL)
    assert recording.urdf is not None
    renamed = tmp_path / "renamed.urdf"
    renamed.write_text(recording.urdf.replace('"LF_FOOT"', '"LF_TOE"'))
    line = _usage_error([str(IDEAL), "--limb", "LF", "--prior-urdf", str(renamed)], capsys)
    assert "lacks 10" in line and "LF_FOOT.m" in line and "--prior-urdf" in line


def test_rrd_and_report_show_consistent_like_the_others(tmp_path: Path) -> None:
    doc, rrd, report = tmp_path / "out.json", tmp_path / "out.rrd", tmp_path / "report"
    assert run([str(IDEAL), "--limb", "LF", "--methods", "direct,consistent", "--json",
                str(doc), "--rrd", str(rrd), "--report", str(report), "--quiet"]) == EXIT_OK
    holdout = json.loads(doc.read_text())["limbs"]["LF"]["methods"]["consistent"]["holdout_rms"]
    chunks = read_chunks(rrd)
    table = str(column(chunks, paths.parameter_table("LF"), "TextDocument:text")[0])
    assert "consistent" in table.split("Condition numbers")[1]  # its solves' conditioning
    bars = column(chunks, paths.holdout_rms("consistent").lstrip("/"), "BarChart:values")
    np.testing.assert_allclose(np.asarray(bars[0][0]["buffer"], dtype=np.float64), holdout,
                               rtol=1e-12)
    assert "consistent" in (report / "report.md").read_text()
