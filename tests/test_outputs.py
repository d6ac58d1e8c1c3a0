"""The one output helper: atomic commits that never replace what they must not."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from legid.errors import OutputError
from legid.outputs import AtomicFile, AtomicFolder, check_target, discard_pending, write_text


def test_a_committed_file_has_ordinary_permissions_and_no_temporary_remains(
    tmp_path: Path,
) -> None:
    target = tmp_path / "sub" / "out.json"
    write_text("{}\n", target, force=False)
    assert target.read_text() == "{}\n"
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~mask
    assert [p.name for p in target.parent.iterdir()] == ["out.json"]


def test_an_existing_file_is_refused_before_the_work_and_replaced_only_with_force(
    tmp_path: Path,
) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(OutputError, match="exists") as info:
        AtomicFile(target, force=False)
    assert info.value.exists
    write_text("new", target, force=True)
    assert target.read_text() == "new"


def test_a_file_that_appears_while_writing_is_not_replaced(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    out = AtomicFile(target, force=False)
    out.temp.write_text("mine")
    target.write_text("another process's")  # created after the start-up check
    with pytest.raises(OutputError, match="appeared"):
        out.commit()
    out.discard()
    assert target.read_text() == "another process's"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_an_exception_leaves_the_target_untouched(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    with pytest.raises(RuntimeError), AtomicFile(target, force=False) as out:
        out.temp.write_text("half")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_symlinks_folders_and_empty_paths_are_refused(tmp_path: Path) -> None:
    (tmp_path / "real").write_text("x")
    (tmp_path / "link").symlink_to(tmp_path / "real")
    with pytest.raises(OutputError, match="symbolic link"):
        check_target(tmp_path / "link", force=True)
    with pytest.raises(OutputError, match="is a folder"):
        check_target(tmp_path, force=True)
    with pytest.raises(OutputError, match="empty"):
        check_target("", force=True)


def test_a_folder_output_replaces_only_an_earlier_output(tmp_path: Path) -> None:
    target = tmp_path / "report"
    with AtomicFolder(target, force=False, marker="report.md") as out:
        (out.temp / "report.md").write_text("one")
    assert (target / "report.md").read_text() == "one"
    with AtomicFolder(target, force=True, marker="report.md") as out:
        (out.temp / "report.md").write_text("two")
    assert (target / "report.md").read_text() == "two"
    other = tmp_path / "photos"
    other.mkdir()
    (other / "cat.jpg").write_text("x")
    with pytest.raises(OutputError, match="not an earlier output"):
        AtomicFolder(other, force=True, marker="report.md")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["photos", "report"]


def test_pending_temporaries_are_removed_by_discard_pending(tmp_path: Path) -> None:
    out = AtomicFile(tmp_path / "a.bin", force=False)
    folder = AtomicFolder(tmp_path / "dir", force=False)
    assert out.temp.exists() and folder.temp.exists()
    discard_pending()
    assert list(tmp_path.iterdir()) == []
