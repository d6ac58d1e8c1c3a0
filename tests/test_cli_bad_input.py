"""Bad input to legid-analyze (issue 19 items 8 and 14): one line on stderr, exit 2 (usage) or 1
(data), no traceback, no output file; the small things a new user meets."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

import legid
from legid.cli import build_parser, run
from legid.command_errors import EXIT_DATA, EXIT_USAGE
from recorder.scenarios import ScenarioConfig

BINARY = bytes(range(256)) * 4

Case = Callable[[Path, Path], list[str]]


def _binary(tmp: Path, name: str) -> str:
    path = tmp / name
    path.write_bytes(BINARY)
    return str(path)


def _folder(tmp: Path) -> str:
    (tmp / "somedir").mkdir()
    return str(tmp / "somedir")


def _symlink(tmp: Path) -> str:
    (tmp / "link").symlink_to(tmp / "elsewhere")
    return str(tmp / "link")


def _under_a_file(tmp: Path) -> str:
    (tmp / "plain").write_text("x")
    return str(tmp / "plain" / "out.json")


def _bad_yaml(tmp: Path) -> str:
    bag = tmp / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: [5\n  storage_identifier: : sqlite3\n")
    (bag / "bag_0.db3").write_bytes(b"")
    return str(bag)


def _fifo(tmp: Path) -> str:
    os.mkfifo(tmp / "fifo")
    return str(tmp / "fifo")


CASES: dict[str, tuple[Case, int]] = {
    "min-speed nan": (lambda log, t: [str(log), "--min-speed", "nan"], EXIT_USAGE),
    "contact-cutoff -1": (lambda log, t: [str(log), "--contact-cutoff", "-1"], EXIT_USAGE),
    "json empty": (lambda log, t: [str(log), "--json", ""], EXIT_USAGE),
    "encoder-resolution inf": (lambda log, t: [str(log), "--encoder-resolution", "inf"],
                               EXIT_USAGE),
    "params missing": (lambda log, t: [str(log), "--params", str(t / "no.json")], EXIT_USAGE),
    "params binary": (lambda log, t: [str(log), "--params", _binary(t, "p.json")], EXIT_USAGE),
    "urdf binary": (lambda log, t: [str(log), "--urdf", _binary(t, "r.urdf")], EXIT_USAGE),
    "topics-file binary": (lambda log, t: [str(log), "--topics-file", _binary(t, "t.toml")],
                           EXIT_USAGE),
    "json at a folder": (lambda log, t: [str(log), "--json", _folder(t)], EXIT_USAGE),
    "json not writable": (lambda log, t: [str(log), "--json", _under_a_file(t)], EXIT_USAGE),
    "report at a symlink": (lambda log, t: [str(log), "--report", _symlink(t)], EXIT_USAGE),
    "report not writable": (lambda log, t: [str(log), "--report", _under_a_file(t)],
                            EXIT_USAGE),
    "limb in lower case": (lambda log, t: [str(log), "--limb", "lf"], EXIT_USAGE),
    "rosbag2 with bad YAML": (lambda log, t: [_bad_yaml(t)], EXIT_DATA),
    "FIFO as the log": (lambda log, t: [_fifo(t)], EXIT_DATA),
}


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_is_one_line_and_writes_nothing(
        name: str, short_hang: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    make, code = CASES[name]
    argv = make(short_hang, tmp_path)
    before = set(tmp_path.rglob("*"))
    assert run(argv) == code
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("legid-analyze: error: ") and "Traceback" not in captured.err
    assert "internal error" not in err[0]
    assert set(tmp_path.rglob("*")) == before, "an output was written"
    if code == EXIT_USAGE and name != "limb in lower case":
        assert captured.out == "", "usage errors print nothing on stdout"


def test_lower_case_limb_suggests_the_name(short_hang: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert run([str(short_hang), "--limb", "lf"]) == EXIT_USAGE
    assert "did you mean LF?" in capsys.readouterr().err


def test_a_library_warning_does_not_reach_stderr(
        short_hang: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    import numpy as np

    import legid.pipeline

    real = legid.pipeline.analyze

    def noisy(*args: object, **kwargs: object) -> legid.Analysis:
        with np.errstate(divide="warn"):
            np.log(np.zeros(1))  # a numpy RuntimeWarning in the middle of the analysis
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(legid.pipeline, "analyze", noisy)
    assert run([str(short_hang), "--limb", "LF", "--methods", "direct"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert "RuntimeWarning" in captured.out.split("warnings:")[1]


def test_help_lists_all_for_methods() -> None:
    text = build_parser().format_help()
    methods = text.split("--methods METHODS")[-1].split("--filter")[0]
    assert "'all'" in methods and "'none'" in methods


def test_repr_of_an_analysis_is_short(short_hang: Path) -> None:
    analysis = legid.analyze(short_hang, legid.AnalysisOptions(limbs=("LF",),
                                                               methods=("direct",)))
    assert len(repr(analysis)) < 300


def test_readme_python_example_runs_as_written(short_hang: Path) -> None:
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    assert "legid.to_document(analysis)" in readme
    code = ("import sys, legid\n"
            "analysis = legid.analyze(sys.argv[1], legid.AnalysisOptions(limbs=('LF',), "
            "methods=('direct',)))\n"
            "doc = legid.to_document(analysis)\n"
            "assert doc['limbs']['LF']['base_parameters']\n")
    proc = subprocess.run([sys.executable, "-c", code, str(short_hang)], capture_output=True,
                          text=True, check=False, env={**os.environ, "PYTHONWARNINGS": "error"})
    assert proc.returncode == 0, proc.stderr


SHAKE_3S = ScenarioConfig(scenario="shake", profile="ideal", duration_s=3.0, seed=1)


@pytest.mark.parametrize("ablation", [{"rotation": False}, {"use_imu": False}])
def test_ablation_is_blamed_not_the_recording(recorded: Callable[[ScenarioConfig], Path],
                                              ablation: dict[str, bool]) -> None:
    shake = recorded(SHAKE_3S)
    ablated = legid.analyze(shake, legid.AnalysisOptions(limbs=("LF",), methods=("direct",),
                                                         **ablation))  # type: ignore[arg-type]
    poor = [w for w in ablated.warnings if "poorly" in w]
    assert poor, ablated.warnings  # the ablated model predicts the moving body's torques badly
    assert all("the ablation, not the recording" in w and "record a longer" not in w
               for w in poor)


def test_no_imu_on_a_fixed_body_blames_nothing(short_hang: Path) -> None:
    fixed = legid.analyze(short_hang, legid.AnalysisOptions(limbs=("LF",), methods=("direct",),
                                                            use_imu=False))
    assert fixed.setup.ablated is None
