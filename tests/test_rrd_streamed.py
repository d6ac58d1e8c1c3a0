"""The ``.rrd`` of a streamed log (``legid.diagnostics.streamed``) against the whole log's.

A log analyzed block by block is written block by block: each block's core is conditioned
with the analysis's filters and thinned by the stamp-bin rule of
``legid.diagnostics.decimation``, which depends on each sample's own stamp and its
predecessor's only. So the streamed file must hold the same samples (the same times, exactly)
with the same values as the whole log's: the raw and filtered signals to round-off (the
blocks' cores are conditioned exactly), the predictions as closely as the estimates agree
(``tests/test_streaming.py``: < 1e-9 σ). A sample lost or doubled at a block boundary, a
block's margin filtered differently, or another decimation rule fails it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from legid import analyze
from legid.analysis import Analysis
from legid.cli import run
from legid.diagnostics import paths, write_rrd
from legid.options import AnalysisOptions
from legid.signals import SavgolSettings
from tests.rrd_reading import read_chunks, scalars

LIMB = "LF"
# The same filters for both runs: a stream's first block would otherwise choose its own.
COMMON = dict(limbs=(LIMB,), methods=("direct", "eb"),
              filter_settings=SavgolSettings(window_s=0.051, polyorder=7),
              filter_cutoff_hz={"imu": 3.0}, imu_bias_std=(1e-3, 0.02))


@pytest.fixture(scope="module")
def both(realistic_hang: Path, tmp_path_factory: pytest.TempPathFactory
         ) -> tuple[Analysis, dict[str, list[pa.RecordBatch]], dict[str, list[pa.RecordBatch]]]:
    folder = tmp_path_factory.mktemp("streamed_rrd")
    whole = analyze(realistic_hang, AnalysisOptions(stream="off", **COMMON))  # type: ignore[arg-type]
    streamed = analyze(realistic_hang, AnalysisOptions(stream="on", block_samples=4096,
                                                       **COMMON))  # type: ignore[arg-type]
    assert streamed.streamed and streamed.n_samples > 2 * 4096  # three blocks at least
    write_rrd(whole, folder / "whole.rrd")
    write_rrd(streamed, folder / "streamed.rrd")
    return whole, read_chunks(folder / "whole.rrd"), read_chunks(folder / "streamed.rrd")


def _times(chunks: dict[str, list[pa.RecordBatch]], entity: str) -> np.ndarray:
    values = [t for batch in chunks[entity] if "time" in batch.schema.names
              for t in batch.column("time").cast(pa.int64()).to_pylist()]
    return np.asarray(values, dtype=np.int64)


def test_a_streamed_log_gets_the_whole_logs_rrd(
    both: tuple[Analysis, dict[str, list[pa.RecordBatch]], dict[str, list[pa.RecordBatch]]]
) -> None:
    whole, a, b = both
    assert set(a) == set(b)
    joints = whole.limbs[LIMB].limb.joints
    exact = [paths.joint_signals(LIMB, q) for q in paths.QUANTITIES]
    exact += [paths.imu_signals("angular_velocity"), paths.imu_signals("specific_force"),
              paths.imu("angular_acceleration", "filtered")]
    predicted = [paths.torques(LIMB, j) for j in joints]
    dq = scalars(a, paths.joint_signals(LIMB, "dq"))[:, len(joints):]  # raw, then filtered
    for entity in exact + predicted:
        np.testing.assert_array_equal(_times(b, entity), _times(a, entity), err_msg=entity)
        x, y = scalars(a, entity), scalars(b, entity)
        assert x.shape == y.shape and x.shape[0] > 1000, entity  # 12 s at 100 Hz
        # Each part on its own scale: the torques, and the residuals (after the predictions).
        n_series = (x.shape[1] - 1) // 2
        parts = ([slice(0, 1 + n_series), slice(1 + n_series, None)] if entity in predicted
                 else [slice(None)])
        scale = np.concatenate([np.full(x[:, p].shape[1], np.max(np.abs(x[:, p])))
                                for p in parts])
        if entity in predicted:
            # Coulomb friction is sign(q̇): at rest (|q̇| at round-off) the two runs' q̇, equal
            # to 1e-9 of its range, may have opposite signs. Compare where the joint moves.
            moving = np.abs(dq[:, joints.index(entity.rsplit("/", 1)[1])]) > 1e-6
            assert moving.mean() > 0.5
            x, y = x[moving], y[moving]
        tol = 1e-9 if entity in exact else 1e-7
        assert np.all(np.abs(y - x) <= tol * scale), entity
    for joint in joints:  # the animation: the same frames
        entity = paths.joint_transform(joint)
        np.testing.assert_array_equal(_times(b, entity), _times(a, entity))


def test_the_streamed_rrd_is_decimated_like_the_whole_one(
    both: tuple[Analysis, dict[str, list[pa.RecordBatch]], dict[str, list[pa.RecordBatch]]]
) -> None:
    whole, _, b = both
    t = _times(b, paths.torques(LIMB, whole.limbs[LIMB].limb.joints[0]))
    # The first sample of every 10 ms bin since the first joint stamp, from the whole log's
    # own stamps (the realistic joint clock jitters: steps of about 10 ms).
    t0 = int(whole.inputs.recording.joints.t_ns[0])
    stamps = whole.inputs.signals.t_ns - t0
    bins = stamps // 10_000_000
    first = np.concatenate([[True], bins[1:] != bins[:-1]])
    np.testing.assert_allclose(t, stamps[first], rtol=0, atol=1000)  # ns, from float seconds


def test_the_cli_writes_the_rrd_of_a_streamed_log(
    realistic_hang: Path, tmp_path: Path
) -> None:
    out = tmp_path / "s.rrd"
    assert run([str(realistic_hang), "--limb", LIMB, "--methods", "direct", "--stream", "on",
                "--block-samples", "4096", "--rrd", str(out), "--quiet"]) == 0
    chunks = read_chunks(out)
    assert paths.torques(LIMB, "LF_KFE") in chunks and paths.SUMMARY in chunks
    assert not [p for p in tmp_path.iterdir() if p.name != "s.rrd"]  # no temporary left
