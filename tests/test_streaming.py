"""The streamed analysis (``legid.streaming``) against the whole-log one, and its refusals.

With the same filter settings a stream of 4096-sample blocks must give the whole-log estimates,
standard errors and held-out errors to round-off: the same rows in the same order, the
acceleration-free windows carried across block boundaries, the IMU-bias re-runs and the
encoder correction included. Any lost or doubled row, a window cut at a block boundary or a
filter edge inside a block's core moves the estimates by far more than 1e-9 standard errors.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from legid import analyze, io
from legid.cli import run
from legid.errors import UsageError
from legid.options import AnalysisOptions
from legid.predictions import predict_torques
from legid.signals import FilterSettings, SavgolSettings
from legid.signals.bandwidth import settings_for_bandwidth
from recorder.scenarios import ScenarioConfig, record

LIMBS = ("LF", "RH")


@pytest.fixture(scope="module")
def log(realistic_hang: Path) -> Path:
    return realistic_hang


def test_time_ranges_read_exactly_the_messages_in_them(log: Path) -> None:
    whole = io.read_recording(log)
    index = io.log_index(log)
    assert index is not None
    cuts = np.linspace(index.start_ns, index.stop_ns + 1, 5).astype(np.int64)
    parts = [io.read_recording(log, time_range=(int(a), int(b) - 1))
             for a, b in itertools.pairwise(cuts)]
    for get in (lambda r: r.joints.position, lambda r: r.joints.effort,
                lambda r: r.imu.angular_velocity, lambda r: r.joints.t_ns):
        np.testing.assert_array_equal(np.concatenate([get(p) for p in parts]), get(whole))
    assert all(p.urdf == whole.urdf and p.truth == whole.truth for p in parts)


@pytest.mark.slow
@pytest.mark.parametrize(("settings", "accel_bias", "rtol"), [
    (SavgolSettings(window_s=0.051, polyorder=7), "auto", 1e-9),
    (settings_for_bandwidth(8.0, 1000.0, kind="kalman", noise_std=1e-5), "off", 1e-9),
    # The accelerometer bias estimated (every direction, σ_b = 0.02): the corrected normal
    # equations of the augmented problem square its larger condition number; measured 1.1e-9.
    (settings_for_bandwidth(8.0, 1000.0, kind="kalman", noise_std=1e-5), "auto", 1e-8),
], ids=["savgol", "kalman-off", "kalman-auto"])
def test_a_stream_of_blocks_gives_the_whole_log_answer(log: Path, settings: FilterSettings,
                                                       accel_bias: str, rtol: float) -> None:
    # filter_settings is the joints' filter; the IMU's is fixed too (by its cutoff), so that
    # the stream's first block and the whole log do not each choose their own.
    common = dict(limbs=LIMBS, filter_settings=settings, imu_bias_std=(1e-3, 0.02),
                  filter_cutoff_hz={"imu": 3.0}, accel_bias=accel_bias)
    whole = analyze(log, AnalysisOptions(stream="off", **common))  # type: ignore[arg-type]
    streamed = analyze(log, AnalysisOptions(stream="on", block_samples=4096,
                                            **common))  # type: ignore[arg-type]
    assert streamed.streamed and not whole.streamed
    assert streamed.n_samples == whole.n_samples > 2 * 4096
    assert streamed.n_identification == whole.n_identification
    assert streamed.duration_s == pytest.approx(whole.duration_s, abs=1e-12)
    assert streamed.setup.encoder_step == whole.setup.encoder_step and whole.setup.encoder_step
    assert set(streamed.warnings) == set(whole.warnings)
    for name in LIMBS:
        a, b = whole.limbs[name], streamed.limbs[name]
        assert a.base.names == b.base.names
        assert a.moving_fraction == pytest.approx(b.moving_fraction, abs=1e-12)
        assert set(a.methods) == set(b.methods) == {"direct", "eb", "eb_accfree",
                                                    "direct_accfree"}
        for method, outcome in a.methods.items():
            other = b.methods[method]
            se = outcome.result.std_errors
            assert np.max(np.abs(outcome.result.estimates - other.result.estimates) / se) < rtol
            np.testing.assert_allclose(other.result.std_errors, se, rtol=rtol)
            assert outcome.holdout_rms is not None and other.holdout_rms is not None
            np.testing.assert_allclose(other.holdout_rms, outcome.holdout_rms, rtol=1e-9)


def test_kalman_influence_reaches_the_impulse_response_floor() -> None:
    """The margin of a Kalman/RTS block grows as its cutoff falls (≈ 1/f_c)."""
    fast = settings_for_bandwidth(8.0, 1000.0, kind="kalman", noise_std=1e-5)
    slow = settings_for_bandwidth(1.0, 1000.0, kind="kalman", noise_std=1e-5)
    ratio = slow.reach_s(1000.0) / fast.reach_s(1000.0)
    cutoffs = fast.cutoff_hz(1000.0) / slow.cutoff_hz(1000.0)
    assert 0.7 * cutoffs < ratio < 1.3 * cutoffs
    sg = SavgolSettings(window_s=0.051, polyorder=7)
    assert sg.reach_s(1000.0) == pytest.approx(0.026)


def test_whole_log_consumers_refuse_a_streamed_analysis(log: Path) -> None:
    streamed = analyze(log, AnalysisOptions(limbs=("LF",), methods=("direct",), stream="on",
                                            block_samples=4096))
    with pytest.raises(UsageError, match="block by block"):
        predict_torques(streamed)


def test_the_cli_streams_and_writes_the_implied_rrd(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out.json"
    rc = run([str(log), "--limb", "LF", "--methods", "direct", "--stream", "on",
              "--block-samples", "4096", "--json", str(out)])
    assert rc == 0
    document = json.loads(out.read_text())
    assert document["signals"]["streamed_blocks_of"] == 4096
    assert (tmp_path / "out.rrd").stat().st_size > 0  # block by block, tests/test_rrd_streamed.py
    assert "diagnostics: " + str(tmp_path / "out.rrd") in capsys.readouterr().out


@pytest.mark.parametrize("flag", [["--report", "rep"]])
def test_the_cli_refuses_whole_log_outputs_when_streaming(
    log: Path, tmp_path: Path, flag: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    rc = run([str(log), "--stream", "on", *[str(tmp_path / f) if f.startswith(("x", "r"))
                                             else f for f in flag]])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert "block by block" in err[0] and "--stream off" in err[0]


def test_a_log_without_a_chunk_index_cannot_be_streamed(
    log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(log.read_bytes()[: log.stat().st_size // 2])
    assert io.log_index(cut) is None
    rc = run([str(cut), "--stream", "on", "--limb", "LF"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "indexed MCAP" in err[0]
    # auto analyzes it whole, as before
    assert analyze(cut, AnalysisOptions(limbs=("LF",), methods=("direct",))).streamed is False


def test_auto_streams_only_long_logs(log: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import legid.streaming as streaming

    options = AnalysisOptions(limbs=("LF",), methods=("direct",))
    assert not streaming.streams(log, options)
    monkeypatch.setattr(streaming, "STREAM_ABOVE_VALUES", 64 * 1000)
    assert streaming.streams(log, options)
    assert not streaming.streams(log, AnalysisOptions(keep_predictions=True))


@pytest.mark.slow
def test_a_streamed_walking_log_skips_the_contact_forces_with_a_note(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    trot = tmp_path / "trot.mcap"
    record(ScenarioConfig(scenario="trot", profile="ideal", duration_s=9.0), trot)
    out = tmp_path / "trot.json"
    rc = run([str(trot), "--limb", "LF", "--methods", "eb", "--stream", "on",
              "--block-samples", "4096", "--json", str(out), "--no-rrd"])
    assert rc == 0, capsys.readouterr().err
    assert "contact forces: not estimated" in capsys.readouterr().out
    assert "contact_forces" not in json.loads(out.read_text())



def test_without_message_counts_the_rate_comes_from_the_first_second(log: Path) -> None:
    """A summary without a statistics record must not make the survey read the whole log."""
    from legid.streaming import StreamedBlocks

    index = io.log_index(log)
    assert index is not None
    blocks = StreamedBlocks(log, AnalysisOptions(stream="on", block_samples=4096))
    bare = io.LogIndex(index.start_ns, index.stop_ns, {})
    assert blocks._rate_guess(bare) == pytest.approx(1000.0, rel=1e-6)
    assert blocks._rate_guess(index) == pytest.approx(1000.0, rel=1e-3)
