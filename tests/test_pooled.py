"""Several logs of one robot identified together (``legid.pooled``, ``legid-analyze A B``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import legid
from legid.errors import RecordingError
from legid.options import AnalysisOptions
from legid.parallel import DaskRunner, ProcessRunner, SerialRunner
from legid.pooled import PooledAnalysis, analyze_logs
from recorder.scenarios import ScenarioConfig
from tests.conftest import Recorder

REALISTIC_A = ScenarioConfig(scenario="hang", profile="realistic", duration_s=4.0, seed=11)
REALISTIC_B = ScenarioConfig(scenario="hang", profile="realistic", duration_s=4.0, seed=12)
IDEAL_A = ScenarioConfig(scenario="hang", profile="ideal", duration_s=3.0, seed=21)
IDEAL_B = ScenarioConfig(scenario="hang", profile="ideal", duration_s=3.0, seed=22)
GO1 = Path(__file__).resolve().parents[2] / "shared" / "external" / "unitree-urdfs" / "go1.urdf"
#: Round-off between two runs of the same sums in another order or process.
SAME = 1e-9
#: Ideal data: every base parameter within max(1 %, 1e-3) of the truth (README).
IDEAL_REL, IDEAL_ABS = 0.01, 1e-3

OPTIONS = AnalysisOptions(limbs=("LF",), methods=("direct", "eb", "eb_accfree"),
                          imu_bias_std=(0.00087, 0.0098))


def _close(a: np.ndarray, b: np.ndarray, rel: float = SAME) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.all(np.abs(a - b) <= rel * np.maximum(np.abs(a), np.abs(b)) + 1e-300))


def _same(x: PooledAnalysis, y: PooledAnalysis) -> None:
    for name, limb in x.analysis.limbs.items():
        other = y.analysis.limbs[name]
        for method, outcome in limb.methods.items():
            a, b = outcome.result, other.methods[method].result
            assert _close(a.estimates, b.estimates), (name, method)
            assert _close(a.std_errors, b.std_errors), (name, method)
            assert _close(outcome.holdout_rms, other.methods[method].holdout_rms)
    for lx, ly in zip(x.logs, y.logs, strict=True):
        for name, limb in lx.limbs.items():
            for method, outcome in limb.methods.items():
                assert _close(outcome.holdout_rms, ly.limbs[name].methods[method].holdout_rms)


def test_one_log_pooled_is_the_one_log_analysis(recorded: Recorder) -> None:
    path = recorded(REALISTIC_A)
    single = legid.analyze(path, OPTIONS)
    pooled = analyze_logs([path], OPTIONS)
    for method, outcome in single.limbs["LF"].methods.items():
        other = pooled.analysis.limbs["LF"].methods[method]
        assert _close(outcome.result.estimates, other.result.estimates)
        assert _close(outcome.result.std_errors, other.result.std_errors)
        assert _close(outcome.holdout_rms, other.holdout_rms)


def test_two_ideal_logs_pooled_recover_the_truth(recorded: Recorder) -> None:
    options = AnalysisOptions(methods=("direct", "eb_accfree"))
    pooled = analyze_logs([recorded(IDEAL_A), recorded(IDEAL_B)], options)
    assert pooled.analysis.n_samples == sum(log.n_samples for log in pooled.logs)
    for limb in pooled.analysis.limbs.values():
        truth = limb.true_values
        assert truth is not None and len(limb.base.names) == 32  # the paper's Table I
        for outcome in limb.methods.values():
            error = np.abs(outcome.result.estimates - truth)
            assert np.all(error <= np.maximum(IDEAL_REL * np.abs(truth), IDEAL_ABS))


def test_pooling_two_realistic_logs_shrinks_the_standard_errors(recorded: Recorder) -> None:
    """Twice the rows of independent noise: the rows' own (iid) standard errors shrink by
    about 1/√2 against either log alone (a lost or doubled log would not). The jackknife's,
    on 4 s logs, are too noisy to compare (benchmarks/bench_pooled.py: 20 s logs)."""
    a, b = recorded(REALISTIC_A), recorded(REALISTIC_B)
    options = AnalysisOptions(limbs=("LF",), methods=("direct",))
    limb = analyze_logs([a, b], options).analysis.limbs["LF"]
    pooled = limb.methods["direct"].result
    for path in (a, b):
        alone = legid.analyze(path, options).limbs["LF"].methods["direct"].result
        assert 0.6 < np.median(pooled.iid_std_errors / alone.iid_std_errors) < 0.8
    truth = limb.true_values
    assert truth is not None
    z = (pooled.estimates - truth) / pooled.std_errors  # calibrated: not over-confident
    assert np.mean(np.abs(z) <= 3.0) >= 0.9


def test_processes_and_a_local_dask_cluster_equal_serial(recorded: Recorder) -> None:
    paths = [recorded(REALISTIC_A), recorded(REALISTIC_B)]
    serial = analyze_logs(paths, OPTIONS, runner=SerialRunner())
    pool = ProcessRunner(2)
    try:
        _same(serial, analyze_logs(paths, OPTIONS, runner=pool))
    finally:
        pool.close()
    pytest.importorskip("distributed")
    cluster = DaskRunner("local", 2)
    try:
        _same(serial, analyze_logs(paths, OPTIONS, runner=cluster))
    finally:
        cluster.close()


def test_a_url_is_read_through_fsspec(recorded: Recorder) -> None:
    pytest.importorskip("fsspec")
    path = recorded(REALISTIC_A)
    options = AnalysisOptions(limbs=("LF",), methods=("direct",))
    by_url = analyze_logs([path.as_uri(), str(path)], options)
    assert by_url.logs[0].source == path.as_uri()
    direct = [log.limbs["LF"].methods["direct"].holdout_rms for log in by_url.logs]
    assert _close(direct[0], direct[1])


@pytest.mark.skipif(not GO1.is_file(), reason="unitree URDFs not present")
def test_logs_of_two_robots_are_refused(recorded: Recorder, tmp_path: Path) -> None:
    paper16 = recorded(IDEAL_A)
    go1 = recorded(ScenarioConfig(scenario="hang", duration_s=1.0, urdf=GO1))
    with pytest.raises(RecordingError, match="not a log of the robot"):
        analyze_logs([paper16, go1], AnalysisOptions(methods=("direct",)))
    from legid.cli import run

    out = tmp_path / "out.json"
    assert run([str(paper16), str(go1), "--methods", "direct", "--json", str(out),
                "--jobs", "1"]) == 1
    assert not out.exists()


def test_cli_pools_a_folder_and_writes_the_sources(recorded: Recorder, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from legid.cli import run

    folder = tmp_path / "logs"
    folder.mkdir()
    for config, name in ((REALISTIC_A, "a.mcap"), (REALISTIC_B, "b.mcap")):
        (folder / name).symlink_to(recorded(config))
    (folder / "notes.txt").write_text("not a log")
    out = tmp_path / "pooled.json"
    assert run([str(folder), "--limb", "LF", "--methods", "direct", "--json", str(out),
                "--jobs", "1"]) == 0
    document = json.loads(out.read_text())
    assert [s["source"] for s in document["sources"]] == ["a.mcap", "b.mcap"]
    assert document["signals"]["n_samples"] == sum(s["n_samples"] for s in document["sources"])
    assert document["limbs"]["LF"]["methods"]["direct"]["estimates"]
    assert "pooled from 2 logs" in capsys.readouterr().out
    assert not (tmp_path / "pooled.rrd").exists()
    # a glob pattern names the same logs
    assert run([str(folder / "*.mcap"), "--limb", "LF", "--methods", "direct", "--quiet",
                "--jobs", "1"]) == 0


def test_cli_refuses_one_log_outputs_and_empty_folders(
        recorded: Recorder, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from legid.cli import run

    a, b = str(recorded(REALISTIC_A)), str(recorded(REALISTIC_B))
    assert run([a, b, "--report", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--report" in err[0] and "pooled" in err[0]
    (tmp_path / "empty").mkdir()
    assert run([str(tmp_path / "empty")]) == 2
    assert "holds no log" in capsys.readouterr().err
    assert run([str(tmp_path / "nothing*.mcap")]) == 2
    assert "matches no file" in capsys.readouterr().err
    assert run([a, b, "--jobs", "0"]) == 2


def test_pooled_accumulators_are_the_accumulator_of_the_stacked_rows() -> None:
    from legid.identification import LimbAccumulator

    rng = np.random.default_rng(5)
    n, p = 3, 5
    W = rng.normal(size=(256, n, p))
    y = rng.normal(size=(256, n))
    E = rng.normal(size=(256, n, p, 2))
    parts = []
    for lo, hi in ((0, 160), (160, 256)):
        acc = LimbAccumulator(n, p, block_rows=16)
        acc.add(W[lo:hi], y[lo:hi], E[lo:hi])
        parts.append(acc)
    whole = LimbAccumulator(n, p, block_rows=16)
    whole.add(W, y, E)
    pooled = LimbAccumulator.pooled(parts)
    assert pooled.n_samples == 256

    def gram(r: np.ndarray) -> np.ndarray:  # R is unique up to row signs: compare RᵀR
        return np.swapaxes(r, -1, -2) @ r

    np.testing.assert_allclose(gram(pooled.batch_factors()), gram(whole.batch_factors()),
                               rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(pooled.batch_error_grams(), whole.batch_error_grams(),
                               rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(gram(pooled.triangular_factors()),
                               gram(whole.triangular_factors()), rtol=1e-12, atol=1e-10)
    with pytest.raises(Exception, match="different shapes"):
        LimbAccumulator.pooled([parts[0], LimbAccumulator(n, p + 1)])
