"""The README's shell commands, read as one session in one folder (issue 19 item 14): no two
commands write the same output, and the contact-force walk-through runs as written (with its
recordings shortened)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
OUTPUT_FLAGS = ("--out", "--json", "--report", "--rrd", "--urdf-out")
PROGRAMS = {"legid-record": "recorder.cli", "legid-analyze": "legid.cli"}


def shell_blocks(markdown: str) -> list[list[list[str]]]:
    """Each ```sh block of ``markdown`` as its commands (argv lists, comments dropped)."""
    blocks = []
    for body in re.findall(r"```sh\n(.*?)```", markdown, flags=re.S):
        commands = [shlex.split(line, comments=True) for line in body.splitlines()]
        blocks.append([c for c in commands if c and c[0] in PROGRAMS])
    return blocks


def outputs(argv: list[str]) -> list[str]:
    """The paths a command writes (its output flags, and the .rrd implied by --json)."""
    found = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a in OUTPUT_FLAGS]
    if argv[0] == "legid-analyze" and "--json" in argv and not {"--rrd", "--no-rrd"} & set(argv):
        found.append(str(Path(argv[argv.index("--json") + 1]).with_suffix(".rrd")))
    return [os.path.normpath(p) for p in found]


def test_no_two_readme_commands_write_the_same_file() -> None:
    seen: dict[str, list[str]] = {}
    for block in shell_blocks((ROOT / "README.md").read_text()):
        for argv in block:
            if "--force" in argv:
                continue
            for path in outputs(argv):
                assert path not in seen, (f"{path} is written by {' '.join(seen[path])} and "
                                          f"again by {' '.join(argv)}")
                seen[path] = argv
    assert seen


@pytest.mark.slow
def test_contact_force_walkthrough_runs_as_written(tmp_path: Path) -> None:
    block = next(b for b in shell_blocks((ROOT / "README.md").read_text())
                 if any("--params" in argv for argv in b))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for argv in block:
        args = ["2" if prev == "--duration" else a
                for prev, a in zip(["", *argv[:-1]], argv, strict=True)]  # 20 s -> 2 s
        proc = subprocess.run([sys.executable, "-m", PROGRAMS[args[0]], *args[1:]],
                              cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=900, check=False)
        assert proc.returncode == 0, (argv, proc.stderr)
        assert proc.stderr == "", (argv, proc.stderr)
        for path in outputs(argv):
            assert (tmp_path / path).exists(), path
    assert (tmp_path / "trot_report" / "report.html").is_file()
