"""The .rrd written by the forked writer holds what ``write_rrd`` writes in process; aborted or
failed writes leave no file behind and fail with one line."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest
from rrd_reading import column, read_chunks, scalars

from legid import AnalysisOptions, analyze
from legid.cli import run
from legid.diagnostics import BackgroundRrdWriter, can_write_in_background, paths, write_rrd
from legid.diagnostics.background import DiagnosticsError
from legid.diagnostics.decimation import display_rows
from legid.errors import UsageError

pytestmark = pytest.mark.skipif(not can_write_in_background(), reason="needs fork (Linux)")

OPTIONS = AnalysisOptions(limbs=("LF", "RH"), methods=("direct", "eb_accfree"),
                          keep_predictions=True)


@pytest.fixture(scope="module")
def log(short_hang: Path) -> Path:
    return short_hang


@pytest.mark.parametrize("keep", [True, False], ids=["kept", "child-evaluated"])
def test_background_file_has_the_in_process_content(log: Path, tmp_path: Path, keep: bool
                                                    ) -> None:
    """Whether the analysis kept its predictions or the child evaluates them (as
    ``legid-analyze --rrd`` does), the file holds what ``write_rrd`` writes in process."""
    background, in_process = tmp_path / "bg.rrd", tmp_path / "ip.rrd"
    writer = BackgroundRrdWriter(background)
    options = dataclasses.replace(OPTIONS, keep_predictions=keep)
    try:
        analysis = analyze(log, options, on_conditioned=writer.start, on_limb=writer.limb_done)
        writer.finish(analysis)
    finally:
        writer.abort()
    write_rrd(analyze(log, OPTIONS), in_process)
    a, b = read_chunks(background), read_chunks(in_process)
    assert set(a) == set(b)
    assert paths.torques("RH", "RH_KFE") in a
    for entity in (paths.torques("RH", "RH_KFE"), paths.torques("LF", "LF_HAA"),
                   paths.joint_signals("LF", "ddq"), paths.imu_signals("specific_force")):
        np.testing.assert_allclose(scalars(a, entity), scalars(b, entity), rtol=1e-12,
                                   atol=1e-12)
    assert column(a, paths.SUMMARY, "TextDocument:text") == column(
        b, paths.SUMMARY, "TextDocument:text")
    assert f"| samples | {analysis.n_samples} at" in str(
        column(a, paths.SUMMARY, "TextDocument:text")[0])
    # The torques are the analysis's own: the measured column is the filtered torque (every
    # 10 ms bin's first sample: the file is decimated for display).
    sig = analysis.inputs.signals
    col = sig.joint_names.index("RH_KFE")
    kept = display_rows(sig.t_ns, t0_ns=int(analysis.inputs.recording.joints.t_ns[0]),
                        full_rate=False)
    np.testing.assert_array_equal(scalars(a, paths.torques("RH", "RH_KFE"))[:, 0],
                                  sig.tau[kept, col])
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def test_abort_leaves_no_file(log: Path, tmp_path: Path) -> None:
    target = tmp_path / "never.rrd"
    writer = BackgroundRrdWriter(target)
    analyze(log, OPTIONS, on_conditioned=writer.start)
    writer.abort()
    assert os.listdir(tmp_path) == []


def test_an_analysis_error_aborts_the_writer(tmp_path: Path, log: Path) -> None:
    target = tmp_path / "out.rrd"
    writer = BackgroundRrdWriter(target)
    def fail(limb: object) -> None:  # an error after the writer started (identification)
        raise RuntimeError("the identification failed")

    with pytest.raises(RuntimeError, match="identification failed"):
        try:
            analyze(log, AnalysisOptions(limbs=("LF",), methods=("direct",)),
                    on_conditioned=writer.start, on_limb=fail)
        finally:
            writer.abort()
    assert os.listdir(tmp_path) == []


def test_existing_target_is_refused_before_any_work(tmp_path: Path) -> None:
    target = tmp_path / "out.rrd"
    target.write_bytes(b"keep")
    with pytest.raises(UsageError, match="exists"):
        BackgroundRrdWriter(target)
    assert target.read_bytes() == b"keep"


def test_finish_without_start_is_a_clear_error(tmp_path: Path, log: Path) -> None:
    writer = BackgroundRrdWriter(tmp_path / "out.rrd")
    analysis = analyze(log, AnalysisOptions(limbs=("LF",), methods=("direct",)))
    with pytest.raises(DiagnosticsError, match="not started"):
        writer.finish(analysis)


def test_cli_reports_an_unwritable_rrd_folder_in_one_line(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    not_a_folder = tmp_path / "a-file"
    not_a_folder.write_text("")
    code = run([str(log), "--limb", "LF", "--methods", "direct", "--rrd",
                str(not_a_folder / "x.rrd"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "cannot write" in err, err


def test_cli_writes_the_rrd_through_the_background_writer(log: Path, tmp_path: Path) -> None:
    out = tmp_path / "cli.rrd"
    assert run([str(log), "--limb", "LF", "--methods", "direct", "--rrd", str(out),
                "--quiet"]) == 0
    chunks = read_chunks(out)
    assert paths.torques("LF", "LF_KFE") in chunks and paths.SUMMARY in chunks
