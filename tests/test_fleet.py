"""``legid-fleet``: a simulated fleet whose one robot's viscous friction rises by 50 %."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from legid.fleet_cli import run
from recorder.scenarios import ScenarioConfig
from tests.conftest import Recorder

#: The realistic profile's residual IMU biases (1σ, docs/sensors.md), as a user would give.
IMU_BIAS = "0.00087,0.0098"
DAY = dict(scenario="hang", profile="realistic", duration_s=5.0)


def _fleet(recorded: Recorder, root: Path) -> Path:
    for robot, seeds, fv in (("healthy", (31, 32), (1.0, 1.0)), ("worn", (41, 42), (1.0, 1.5))):
        (root / robot).mkdir(parents=True)
        for day, (seed, f) in enumerate(zip(seeds, fv, strict=True), start=1):
            log = recorded(ScenarioConfig(seed=seed, fv=f, **DAY))  # type: ignore[arg-type]
            (root / robot / f"day{day}.mcap").symlink_to(log)
    return root


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_rising_friction_is_flagged_on_every_joint_of_the_worn_robot_only(
        recorded: Recorder, tmp_path: Path) -> None:
    fleet = _fleet(recorded, tmp_path / "fleet")
    out = tmp_path / "out"
    assert run([str(fleet), "--out", str(out), "--limb", "LF", "--imu-bias-std", IMU_BIAS,
                "--jobs", "2", "--quiet"]) == 0
    changes = _rows(out / "changes.csv")
    assert {c["robot"] for c in changes} <= {"worn"}
    flagged = {c["parameter"] for c in changes if c["log"] == "day2.mcap"}
    assert {f"LF_{j}.fv" for j in ("HAA", "HFE", "KFE", "AFE")} <= flagged
    for c in changes:
        assert abs(float(c["change_sigma"])) > 4.0
        if c["parameter"].endswith(".fv"):  # the truth: 1 -> 1.5 N·m·s/rad
            assert abs(float(c["previous"]) - 1.0) < 0.1 and abs(float(c["new"]) - 1.5) < 0.1
    summary = _rows(out / "summary.csv")
    assert list(summary[0]) == ["robot", "log", "time", "limb", "parameter", "estimate",
                                "std_error", "method"]
    logs = {(r["robot"], r["log"]) for r in summary}
    assert logs == {(robot, log) for robot in ("healthy", "worn")
                    for log in ("day1.mcap", "day2.mcap", "pooled")}
    assert (out / "worn_changes.png").is_file() and not (out / "healthy_changes.png").exists()
    # an existing output is not replaced without --force
    assert run([str(fleet), "--out", str(out), "--limb", "LF", "--quiet"]) == 2


def test_bad_fleets_get_one_line(recorded: Recorder, tmp_path: Path,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "empty" / "robot").mkdir(parents=True)
    assert run([str(tmp_path / "empty"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds no robot folder" in err[0]
    assert run([str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    assert run([str(tmp_path / "empty"), "--out", str(tmp_path / "o"), "--threshold", "0"]) == 2
    assert not (tmp_path / "o").exists()
