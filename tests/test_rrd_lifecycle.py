"""The .rrd's writer ends with its command, whatever ends it, and leaves nothing behind; an .rrd
is committed without replacing one that appeared meanwhile."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from legid.diagnostics import can_write_in_background
from legid.diagnostics.writer import RrdSession
from legid.errors import OutputError

ROOT = Path(__file__).resolve().parents[1]


def _command(log: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "legid.cli", str(log), "--rrd", str(out), "--quiet", *extra]


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "RERUN_ANALYTICS": "0"}


def _default_interrupt() -> None:
    """In the child before exec: Ctrl-C's default action. A shell starts background commands
    with SIGINT ignored and children inherit that, so the command would (rightly) ignore it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        found |= {int(c) for c in text}
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def test_commit_does_not_replace_a_file_that_appeared(tmp_path: Path) -> None:
    """Checked at the start and at the commit: another run's file written meanwhile wins."""
    target = tmp_path / "out.rrd"
    session = RrdSession(target)
    try:
        target.write_bytes(b"the other run's .rrd")
        with pytest.raises(OutputError, match="appeared while it was written"):
            session.commit()
    finally:
        session.discard()
    assert target.read_bytes() == b"the other run's .rrd"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.rrd"]


def test_two_runs_with_one_rrd_path(short_hang: Path, tmp_path: Path) -> None:
    """Started together, both pass the check at the start; one commits, the other fails with
    exit 2 (without `--force`) and its file is not the one kept."""
    out = tmp_path / "same.rrd"
    runs = [subprocess.Popen(_command(short_hang, out, "--methods", "direct"), env=_env(),
                             stderr=subprocess.PIPE, text=True) for _ in range(2)]
    codes = sorted(run.wait(timeout=600) for run in runs)
    errors = [run.stderr.read() for run in runs if run.stderr is not None]
    assert codes == [0, 2], errors
    assert any("exists" in e and "--force" in e for e in errors), errors
    assert sorted(p.name for p in tmp_path.iterdir()) == ["same.rrd"]
    again = subprocess.run(_command(short_hang, out, "--methods", "direct"), env=_env(),
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 2 and "--force" in again.stderr
    forced = subprocess.run(_command(short_hang, out, "--methods", "direct", "--force"),
                            env=_env(), capture_output=True, text=True, timeout=600)
    assert forced.returncode == 0, forced.stderr


@pytest.mark.skipif(not can_write_in_background(), reason="needs fork (Linux)")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL, signal.SIGINT],
                         ids=["SIGTERM", "SIGKILL", "SIGINT"])
def test_the_writer_ends_with_its_parent(realistic_hang: Path, tmp_path: Path, sig: int
                                         ) -> None:
    """Killed while the child writes: no child survives, no temporary and no output is left."""
    out = tmp_path / "out.rrd"
    run = subprocess.Popen(_command(realistic_hang, out, "--json", str(tmp_path / "o.json")),
                           env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                           preexec_fn=_default_interrupt)
    deadline = time.monotonic() + 300
    children: set[int] = set()
    while time.monotonic() < deadline and run.poll() is None:
        if any(p.name.startswith(f".{out.name}.") and p.name.endswith(".tmp")
               for p in tmp_path.iterdir()):
            children = _children(run.pid)
            if children:
                break
        time.sleep(0.02)
    assert children, "the writer never started"
    run.send_signal(sig)
    run.wait(timeout=120)
    if sig != signal.SIGKILL:
        assert run.returncode in (130, 143), run.stderr.read() if run.stderr else ""
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(_alive(c) for c in children):
        time.sleep(0.05)
    assert not [c for c in children if _alive(c)], "a writer outlived its parent"
    assert sorted(p.name for p in tmp_path.iterdir()) == []
