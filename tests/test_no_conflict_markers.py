"""No merge-conflict markers in the project's text files (a merge once committed some)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_MARKER = re.compile(r"^(<{7}|>{7}) ", re.MULTILINE)
_TEXT = ("*.md", "*.py", "*.toml", "*.cfg", "Makefile")
_SKIP = {".venv", ".git", "node_modules", "build", "dist"}


def test_no_conflict_markers() -> None:
    files = {p for pattern in _TEXT for p in ROOT.rglob(pattern)
             if not _SKIP.intersection(p.relative_to(ROOT).parts)}
    assert len(files) > 50  # the scan sees the project
    offenders = [f"{p.relative_to(ROOT)}:{s.count(chr(10), 0, m.start()) + 1}"
                 for p in sorted(files) for s in [p.read_text(encoding="utf-8", errors="replace")]
                 for m in _MARKER.finditer(s)]
    assert offenders == []
