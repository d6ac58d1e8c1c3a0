"""Links, joints and frames sharing names (issue 14 item 6): a joint ``LF_HAA`` whose child link
is also ``LF_HAA``, fixed joints named after their child links, as several commercial
descriptions are. The recorder, the analysis and the diagnostics must treat such a robot exactly
as the same robot with distinct names."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from robot_files import shared_names
from rrd_reading import column, read_chunks

from legid import AnalysisOptions, analyze
from legid.diagnostics import paths, write_rrd
from legid.io import read_recording
from recorder.scenarios import ScenarioConfig, record

ROOT = Path(__file__).resolve().parents[1]
PAPER16 = ROOT / "recorder" / "robots" / "paper16.urdf"
EXTERNAL = ROOT.parent / "shared" / "external"


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict[str, str]]:
    """A 1 s ideal hang of paper16 with distinct names and the same with shared names."""
    folder = tmp_path_factory.mktemp("shared_names")
    text, renamed = shared_names(PAPER16.read_text(encoding="utf-8"))
    urdf = folder / "paper16_shared.urdf"
    urdf.write_text(text, encoding="utf-8")
    out = []
    for source, name in ((PAPER16, "distinct"), (urdf, "shared")):
        path = folder / f"{name}.mcap"
        record(ScenarioConfig(scenario="hang", duration_s=1.0, seed=3, urdf=source,
                              excitation="table2"), path)
        out.append(path)
    return out[0], out[1], renamed


def test_the_renamed_urdf_really_shares_names(pair: tuple[Path, Path, dict[str, str]]) -> None:
    _, shared, _ = pair
    root = ET.fromstring(read_recording(shared).urdf or "")
    links = {e.get("name") for e in root.findall("link")}
    joints = {e.get("name") for e in root.findall("joint")}
    assert {"LF_HAA", "RH_AFE", "imu"} <= links & joints


def test_recorder_simulates_the_same_robot(pair: tuple[Path, Path, dict[str, str]]) -> None:
    distinct, shared = (read_recording(p) for p in pair[:2])
    assert distinct.joints.names == shared.joints.names
    for field in ("position", "velocity", "effort"):
        np.testing.assert_array_equal(getattr(shared.joints, field),
                                      getattr(distinct.joints, field))
    assert distinct.imu is not None and shared.imu is not None
    np.testing.assert_array_equal(shared.imu.linear_acceleration,
                                  distinct.imu.linear_acceleration)


def test_analysis_and_diagnostics_match_the_distinct_names(
    pair: tuple[Path, Path, dict[str, str]], tmp_path: Path
) -> None:
    distinct_log, shared_log, renamed = pair
    distinct = analyze(distinct_log, AnalysisOptions())
    shared = analyze(shared_log, AnalysisOptions())
    assert set(shared.limbs) == set(distinct.limbs) == {"LF", "RF", "LH", "RH"}
    for name, limb in shared.limbs.items():
        other = distinct.limbs[name]
        assert limb.limb.links == limb.limb.joints  # every link named after its joint
        assert limb.limb.links == tuple(renamed[k] for k in other.limb.links)
        for method, outcome in limb.methods.items():
            np.testing.assert_allclose(outcome.result.estimates,
                                       other.methods[method].result.estimates,
                                       rtol=1e-9, atol=1e-12)
        expected = other.base.expressions()
        for old, new in renamed.items():
            expected = tuple(e.replace(f"{old}.", f"{new}.") for e in expected)
        assert limb.base.expressions() == expected
    out = tmp_path / "shared.rrd"
    write_rrd(shared, out)
    chunks: dict[str, list[pa.RecordBatch]] = read_chunks(out)
    for joint in ("LF_HAA", "RH_AFE"):
        # The joint's transform (logged whole at every displayed sample) moves the link that
        # bears its name, and only that link.
        frames = column(chunks, paths.joint_transform(joint), "Transform3D:child_frame")
        assert frames and all(f == [joint] for f in frames)


def test_unitree_b2w_with_a_shared_name_is_recorded_and_analyzed(tmp_path: Path) -> None:
    """B2-W's fixed joint ``f_oc_link`` has child link ``f_oc_link``."""
    urdf = EXTERNAL / "unitree-urdfs" / "b2w_description.urdf"
    if not urdf.exists():
        pytest.skip("shared/external/unitree-urdfs absent")
    text, _ = shared_names(urdf.read_text(encoding="utf-8"))
    renamed = tmp_path / "b2w_shared.urdf"
    renamed.write_text(text, encoding="utf-8")
    path = tmp_path / "b2w.mcap"
    record(ScenarioConfig(scenario="hang", duration_s=1.0, seed=2, urdf=renamed), path)
    analysis = analyze(path, AnalysisOptions(methods=("direct",)))
    assert set(analysis.limbs) == {"FL", "FR", "RL", "RR"}
    for limb in analysis.limbs.values():
        assert limb.limb.links == limb.limb.joints
        assert np.isfinite(limb.methods["direct"].result.estimates).all()
