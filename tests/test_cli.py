"""legid-analyze's command line: usage errors are one line with exit code 2, never a traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from legid.cli import run
from legid.command_errors import EXIT_USAGE


@pytest.mark.parametrize(
    "argv",
    [
        ["--no-such-option", "x.mcap"],
        [],
        ["missing.mcap"],
        ["x.mcap", "--methods", "direct,magic"],
        ["x.mcap", "--holdout", "1.5"],
        ["x.mcap", "--filter", "butterworth"],
        ["x.mcap", "--friction", "viscous,sticky"],
    ],
)
def test_usage_errors_exit_2_with_one_line(
    argv: list[str],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    if argv and argv[0] == "x.mcap":
        (tmp_path / "x.mcap").write_bytes(b"")
    assert run(argv) == EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("legid-analyze: error: ")


def test_existing_json_is_not_overwritten_without_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "x.mcap"
    log.write_bytes(b"")
    out = tmp_path / "out.json"
    out.write_text("keep me")
    assert run([str(log), "--json", str(out)]) == EXIT_USAGE
    assert out.read_text() == "keep me"
    assert "--force" in capsys.readouterr().err


def test_console_script_help_exits_0() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "legid.cli", "--help"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0
    assert "--holdout" in proc.stdout


def test_an_internal_error_is_one_line_and_a_traceback_only_with_debug(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import legid.pipeline

    def broken(*_: object, **__: object) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(legid.pipeline, "analyze", broken)
    log = tmp_path / "x.mcap"
    log.write_bytes(b"")
    assert run([str(log)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "internal error: RuntimeError: boom" in err[0]
    with pytest.raises(RuntimeError):
        run([str(log), "--debug"])
