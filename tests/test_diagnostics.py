"""The .rrd read back: every limb and joint has its entities, with as many samples as the
analysis and the analysis's own values; writes are atomic; odd URDFs still load."""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
import rerun.blueprint as rrb
import rerun.urdf as rru
from rrd_reading import column as _column
from rrd_reading import read_chunks
from rrd_reading import scalars as _scalars

from legid import AnalysisOptions, analyze
from legid.analysis import Analysis
from legid.diagnostics import default_rrd_path, paths, write_rrd
from legid.diagnostics.blueprint import default_blueprint
from legid.diagnostics.decimation import DISPLAY_RATE_HZ
from legid.diagnostics.robot import sanitize_urdf
from legid.errors import UsageError
from legid.recording import WrenchSamples

EXTERNAL = Path(__file__).resolve().parents[2] / "shared" / "external"
#: Scalars are stored as float64 and read back bit for bit; the time column as int64 ns, so a
#: time in seconds round-trips to the nanosecond.
TIME_TOL_S = 1e-9


@pytest.fixture(scope="module")
def analysis(short_hang: Path) -> Analysis:
    return analyze(short_hang, AnalysisOptions())


@pytest.fixture(scope="module")
def rrd(analysis: Analysis, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rrd") / "hang.rrd"
    write_rrd(analysis, out, full_rate=True)  # every sample: compared with the analysis
    return out


@pytest.fixture(scope="module")
def chunks(rrd: Path) -> dict[str, list[pa.RecordBatch]]:
    return read_chunks(rrd)


def _times_s(chunks: dict[str, list[pa.RecordBatch]], entity: str) -> np.ndarray:
    return np.array([t.total_seconds() for t in _column(chunks, entity, "time")])


def test_every_limb_and_joint_has_its_entities(
    analysis: Analysis, chunks: dict[str, list[pa.RecordBatch]]
) -> None:
    expected = {paths.SUMMARY, paths.EVENTS}
    for name, limb in analysis.limbs.items():
        for joint in limb.limb.joints:
            expected |= {paths.torques(name, joint), paths.joint_transform(joint)}
        for qty in paths.QUANTITIES:
            expected.add(paths.joint_signals(name, qty))  # raw and filtered: one clock
        for method in limb.methods:
            expected |= {paths.holdout_rms(method)}
        expected |= {paths.parameter_table(name)}
    # Raw and filtered IMU share one entity (one clock); ω̇ has no raw series.
    expected |= {paths.imu_signals("angular_velocity"), paths.imu_signals("specific_force"),
                 paths.imu("angular_acceleration", "filtered")}
    missing = sorted(expected - set(chunks))
    assert not missing, missing


def test_series_have_as_many_samples_as_the_analysis(
    analysis: Analysis, chunks: dict[str, list[pa.RecordBatch]]
) -> None:
    n = analysis.inputs.signals.t_s.shape[0]
    for name, limb in analysis.limbs.items():
        n_series = len(limb.methods) + 1  # methods + truth
        for joint in limb.limb.joints:
            # measured, the predictions, their residuals
            assert _scalars(chunks, paths.torques(name, joint)).shape == (n, 1 + 2 * n_series)
        for qty in paths.QUANTITIES:
            shape = _scalars(chunks, paths.joint_signals(name, qty)).shape
            assert shape == (n, 2 * len(limb.limb.joints))  # raw, then filtered


def test_values_are_the_analysis_arrays(
    analysis: Analysis, chunks: dict[str, list[pa.RecordBatch]]
) -> None:
    sig, raw = analysis.inputs.signals, analysis.inputs.recording.joints
    name, limb = next(iter(analysis.limbs.items()))
    joint = limb.limb.joints[-1]
    col, col_raw = sig.joint_names.index(joint), raw.names.index(joint)
    k = limb.limb.joints.index(joint)

    torques = _scalars(chunks, paths.torques(name, joint))
    np.testing.assert_array_equal(torques[:, 0], sig.tau[:, col])
    np.testing.assert_allclose(_times_s(chunks, paths.torques(name, joint)), sig.t_s,
                               rtol=0, atol=TIME_TOL_S)
    q = _scalars(chunks, paths.joint_signals(name, "q"))
    n_joints = len(limb.limb.joints)
    np.testing.assert_array_equal(q[:, n_joints + k], sig.q[:, col])
    # The raw encoder reading at each conditioned stamp (the conditioned clock is the raw one,
    # its filter edges trimmed).
    start = int(np.flatnonzero(raw.t_ns == sig.t_ns[0])[0])
    np.testing.assert_array_equal(q[:, k], raw.position[start:start + q.shape[0], col_raw])
    gyro = _scalars(chunks, paths.imu_signals("angular_velocity"))  # raw x y z, filtered
    assert sig.omega is not None and analysis.inputs.recording.imu is not None
    np.testing.assert_array_equal(gyro[:, 3:], sig.omega)
    imu = analysis.inputs.recording.imu
    at = np.searchsorted(imu.t_ns, sig.t_ns)
    np.testing.assert_array_equal(gyro[:, :3], np.asarray(imu.angular_velocity)[at])

    for method, outcome in limb.methods.items():
        bars = np.asarray(_column(chunks, paths.holdout_rms(method),
                                  "BarChart:values")[0][0]["buffer"], dtype=np.float64)
        assert outcome.holdout_rms is not None  # the first limb's joints come first
        np.testing.assert_array_equal(bars[: len(limb.limb.joints)], outcome.holdout_rms)
        # Residual = measured − prediction, logged as its own column after the predictions.
        s = 1 + list(limb.methods).index(method)
        residual = torques[:, len(limb.methods) + 1 + s]
        np.testing.assert_allclose(residual, torques[:, 0] - torques[:, s], rtol=0, atol=1e-12)


def test_default_rrd_is_decimated_for_display(
    analysis: Analysis, chunks: dict[str, list[pa.RecordBatch]], tmp_path: Path
) -> None:
    """By default every long series keeps the first sample of every 1/DISPLAY_RATE_HZ bin of
    time since the log's first joint stamp (every 10th at 1 kHz), the actual values at those
    samples, and the file is several times smaller."""
    out = tmp_path / "light.rrd"
    write_rrd(analysis, out)
    light = read_chunks(out)
    sig, raw = analysis.inputs.signals, analysis.inputs.recording.joints
    t0 = int(raw.t_ns[0])

    def first_of_bins(t_ns: np.ndarray) -> np.ndarray:
        bins = [(int(t) - t0) // round(1e9 / DISPLAY_RATE_HZ) for t in t_ns]
        return np.array([i for i in range(len(bins)) if i == 0 or bins[i] != bins[i - 1]])

    kept = first_of_bins(sig.t_ns)
    assert 0.09 < kept.shape[0] / sig.t_s.shape[0] < 0.11  # a 1 kHz log: every 10th
    name, limb = next(iter(analysis.limbs.items()))
    for entity in (paths.torques(name, limb.limb.joints[0]),
                   paths.joint_signals(name, "dq"),
                   paths.imu_signals("angular_velocity")):
        np.testing.assert_array_equal(_scalars(light, entity), _scalars(chunks, entity)[kept])
        np.testing.assert_allclose(_times_s(light, entity), _times_s(chunks, entity)[kept],
                                   rtol=0, atol=TIME_TOL_S)
    full = tmp_path / "full.rrd"
    write_rrd(analysis, full, full_rate=True)
    assert out.stat().st_size < 0.5 * full.stat().st_size


def test_truth_prediction_follows_the_measured_torque(
    analysis: Analysis, chunks: dict[str, list[pa.RecordBatch]]
) -> None:
    # Physics: on an ideal simulated log, W_b(q, q̇, q̈, IMU) · δ_b,true is the motor torque.
    # What remains is differentiation error and Coulomb stiction at velocity reversals, so the
    # median residual (not the RMS) is compared with the torque's RMS: 1% is 20–100× above
    # the median filter error measured on these logs and far below a wrong model (≥ 10%).
    for name, limb in analysis.limbs.items():
        for joint in limb.limb.joints:
            torques = _scalars(chunks, paths.torques(name, joint))
            # measured, the methods, truth, then the residuals
            measured, truth = torques[:, 0], torques[:, 1 + len(limb.methods)]
            scale = np.sqrt(np.mean(measured**2))
            assert np.median(np.abs(measured - truth)) < 0.01 * scale, (name, joint)


def test_robot_is_animated_with_the_recorded_joints(
    analysis: Analysis, chunks: dict[str, list[pa.RecordBatch]], tmp_path: Path
) -> None:
    recording = analysis.inputs.recording
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(sanitize_urdf(recording.urdf or "", None))
    tree = rru.UrdfTree.from_file_path(urdf, entity_path_prefix=paths.ROBOT)
    for index in (1, 6):
        joint = recording.joints.names[index]
        entity = paths.joint_transform(joint)
        child = _column(chunks, entity, "Transform3D:child_frame")
        quats = np.asarray(_column(chunks, entity, "Transform3D:quaternion"),
                           dtype=np.float64).reshape(-1, 4)
        urdf_joint = tree.get_joint_by_name(joint)
        assert urdf_joint is not None
        assert child and all(c == [urdf_joint.child_link] for c in child)  # every row
        assert quats.shape[0] > 10
        # Joint motion changes the joint's rotation: the quaternions are not all the rest pose.
        assert np.ptp(quats, axis=0).max() > 1e-3
        # Each rotation is the one Rerun's own URDF loader computes for the recorded angle
        # (the fixture's file is written at full rate: row k is sample k·step, step 1).
        step = recording.joints.position.shape[0] // quats.shape[0]
        for k in (0, quats.shape[0] // 2, quats.shape[0] - 1):
            angle = float(recording.joints.position[k * step, index])
            expected = urdf_joint.compute_transform(angle, clamp=False).quaternion
            assert expected is not None
            q = np.asarray(expected.as_arrow_array().to_pylist()[0], dtype=np.float64)
            assert min(np.abs(quats[k] - q).max(), np.abs(quats[k] + q).max()) < 1e-6
    assert any(p.startswith(f"{paths.ROBOT}/") and "visual" in p for p in chunks)


def test_rerun_verifies_the_file(rrd: Path) -> None:
    exe = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    if exe is None:
        pytest.skip("the rerun CLI is not installed")
    done = subprocess.run([exe, "rrd", "verify", str(rrd)], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "RERUN_ANALYTICS": "0"})
    assert done.returncode == 0, done.stderr


def test_existing_output_is_refused_then_replaced_with_force(
    analysis: Analysis, tmp_path: Path
) -> None:
    out = tmp_path / "a.rrd"
    out.write_bytes(b"keep")
    with pytest.raises(UsageError, match="exists"):
        write_rrd(analysis, out)
    assert out.read_bytes() == b"keep"
    small = dataclasses.replace(analysis, limbs=dict(list(analysis.limbs.items())[:1]))
    write_rrd(small, out, force=True)
    assert out.stat().st_size > 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.rrd"]  # no temporary left


def test_contacts_are_logged_when_the_log_has_them(analysis: Analysis, tmp_path: Path) -> None:
    t_ns = analysis.inputs.recording.joints.t_ns[::10]
    force = np.column_stack([np.sin(t_ns * 1e-9), np.cos(t_ns * 1e-9), 50.0 + 0 * t_ns])
    wrench = WrenchSamples(t_ns=t_ns, frame_id="world", force=force, torque=0 * force)
    assert analysis.inputs is not None
    recording = dataclasses.replace(analysis.inputs.recording, contacts={"LF_FOOT": wrench})
    limbs = dict(list(analysis.limbs.items())[:1])
    inputs = dataclasses.replace(analysis.inputs, recording=recording)
    out = tmp_path / "c.rrd"
    write_rrd(dataclasses.replace(analysis, inputs=inputs, limbs=limbs), out)
    got = read_chunks(out)
    np.testing.assert_array_equal(_scalars(got, paths.contact("LF_FOOT", "true")), force)


def test_default_path_is_beside_the_json(tmp_path: Path) -> None:
    assert default_rrd_path("logs/run.mcap", tmp_path / "out.json") == tmp_path / "out.rrd"
    assert default_rrd_path("logs/run.mcap") == Path("run.rrd")


@pytest.mark.parametrize("name", ["go2_description.urdf", "aliengo.urdf", "b2w_description.urdf"])
def test_unitree_urdfs_without_meshes_load_after_sanitizing(name: str, tmp_path: Path) -> None:
    source = EXTERNAL / "unitree-urdfs" / name
    if not source.exists():
        pytest.skip("shared/external/unitree-urdfs is not available")
    text = source.read_text()
    clean = tmp_path / "robot.urdf"
    clean.write_text(sanitize_urdf(text, None))
    tree = rru.UrdfTree.from_file_path(clean)
    n_joints = len(ET.fromstring(text).findall("joint"))
    assert len(tree.joints()) == n_joints  # no joint lost with the meshes
    assert "mesh" not in clean.read_text()


def test_a_resampled_clock_gets_raw_and_filtered_entities(analysis: Analysis,
                                                          tmp_path: Path) -> None:
    """When the conditioned stamps are not raw stamps (a resampled clock), the raw series keep
    their own clock on their own entity."""
    import rerun as rr

    from legid.diagnostics.series import Span, log_joint_signals

    inputs = analysis.inputs
    shifted = dataclasses.replace(inputs.signals, t_ns=inputs.signals.t_ns + 500_000)
    rec = rr.RecordingStream("test", send_properties=False)
    rec.save(str(tmp_path / "r.rrd"))
    name, limb = next(iter(analysis.limbs.items()))
    log_joint_signals(rec, Span.whole(inputs.recording, shifted), {name: limb.limb.joints})
    rec.flush()
    rec.disconnect()
    chunks = read_chunks(tmp_path / "r.rrd")
    raw = _scalars(chunks, paths.joint_signal(name, "q", "raw"))
    filtered = _scalars(chunks, paths.joint_signal(name, "q", "filtered"))
    assert paths.joint_signals(name, "q") not in chunks
    assert raw.shape[1] == filtered.shape[1] == len(limb.limb.joints)
    t_raw = inputs.recording.joints.t_ns
    bins = (t_raw - t_raw[0]) // round(1e9 / DISPLAY_RATE_HZ)
    assert raw.shape[0] == np.unique(bins).shape[0]  # thinned on its own clock
    assert filtered.shape[0] < raw.shape[0]  # the filter's edges are trimmed


def _views(part: object) -> list[rrb.TimeSeriesView]:
    """Every time series view inside a blueprint part."""
    if isinstance(part, rrb.TimeSeriesView):
        return [part]
    contents = getattr(part, "contents", None)
    return [v for c in contents or () for v in _views(c)] if isinstance(
        contents, (list, tuple)) else []


def test_torque_and_residual_views_split_each_joint_entity(
    analysis: Analysis, chunks: dict[str, list[pa.RecordBatch]]
) -> None:
    """A joint's torque view draws and names the measured torque and the predictions, its
    residual view the residuals, of the one entity both show; no column is drawn in both,
    and every column is drawn in one."""
    series = {name: list(limb.prediction_parameters()) for name, limb in analysis.limbs.items()}
    blueprint = default_blueprint(analysis.setup, robot=None, series=series)
    views = _views(blueprint.root_container)
    for name, limb in analysis.limbs.items():
        n_series = len(limb.methods) + 1  # methods + truth
        for joint in limb.limb.joints:
            entity = paths.torques(name, joint)
            shown = [v for v in views if str(v.origin) == entity]
            assert len(shown) == 2, entity
            drawn = []
            for view in shown:
                (lines,) = view.defaults
                assert isinstance(lines, rr.SeriesLines)
                assert lines.names is not None and lines.visible_series is not None
                names = lines.names.as_arrow_array().to_pylist()
                visible = lines.visible_series.as_arrow_array().to_pylist()
                assert len(names) == len(visible) == _scalars(chunks, entity).shape[1]
                drawn.append(np.array(visible))
                # the drawn series are named: measured and the predictions, or the residuals
                labels = [n for n, v in zip(names, visible, strict=True) if v]
                assert labels in (["measured", *series[name]], series[name]), labels
            torque, residual = drawn
            np.testing.assert_array_equal(torque, np.arange(1 + 2 * n_series) <= n_series)
            np.testing.assert_array_equal(residual, ~torque)
