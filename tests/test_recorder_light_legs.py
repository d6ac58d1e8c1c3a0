"""Light legs with small link inertias record ``hang`` with the defaults (issue 15 leftovers).

pybullet_data's mini_cheetah (legs of 1.4 kg, a leg mode of 0.5 g·m²) stopped at once as
unstable (73.5 rad/s in the first second against 2 rad/s commanded): the ``fourier``
excitation's diagonal PD (gains from diag M) is an explicit control step that diverges once
h·λ_max(M⁻¹K_d) > 2 (11 on this leg); and PyBullet had set the inertia of its four thighs to
zero (their principal moments break the triangle inequality by 4.2 %), so the simulated body
was not the one the log's truth describes. The expected values here come from pinocchio (an
independent rigid-body check of the logged torques) and from PyBullet's own reading of the
prepared URDF.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pybullet as pb
import pytest
from robot_files import MINI_CHEETAH, robot_file

from legid.io import read_recording
from recorder.cli import main as record_cli
from recorder.urdf_prep import physical_inertia, prepare_urdf


def test_mini_cheetah_hangs_and_its_logged_torques_close_against_pinocchio(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from test_recorder_physics import CLOSURE_TOL, closure_error

    out = tmp_path / "hang.mcap"
    code = record_cli(["--urdf", str(robot_file(MINI_CHEETAH)), "--duration", "1.5",
                       "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 0, err  # before: "the simulation is unstable: ... 73.5 rad/s", exit 1
    repaired = [line for line in err.splitlines() if "triangle inequality" in line]
    assert len(repaired) == 1 and all(f"thigh_{leg}" in repaired[0]
                                      for leg in ("fr", "fl", "hr", "hl"))
    recording = read_recording(out)
    assert recording.truth is not None and recording.joints.velocity is not None
    assert np.max(np.abs(recording.joints.velocity)) < 10.0  # the commanded peak is 3.5 rad/s
    logged = SimpleNamespace(urdf=recording.urdf, imu=recording.imu, joints=recording.joints,
                             parameters=recording.truth)
    errors = closure_error(logged)  # type: ignore[arg-type]
    # the thighs simulated without inertia: the truth's torques missed the logged ones
    assert np.median(errors) < CLOSURE_TOL and np.quantile(errors, 0.99) < CLOSURE_TOL


def _pybullet_moments(urdf: Path | str) -> dict[str, np.ndarray]:
    """Principal moments [kg·m²] PyBullet simulates for every link of the file ``urdf`` (or
    of the URDF text ``urdf``, its meshes absolute)."""
    client = pb.connect(pb.DIRECT)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            path = str(urdf)
            if isinstance(urdf, str):
                path = os.path.join(tmp, "robot.urdf")
                Path(path).write_text(urdf, encoding="utf-8")
            robot = pb.loadURDF(path, useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                                physicsClientId=client)
        return {
            pb.getJointInfo(robot, i, physicsClientId=client)[12].decode():
            np.sort(pb.getDynamicsInfo(robot, i, physicsClientId=client)[2])
            for i in range(pb.getNumJoints(robot, physicsClientId=client))
        }
    finally:
        pb.disconnect(physicsClientId=client)


def test_an_inertia_pybullet_would_zero_is_simulated_as_the_truth_records() -> None:
    import pinocchio as pin

    urdf = robot_file(MINI_CHEETAH)
    raw = urdf.read_text(encoding="utf-8")
    assert np.all(_pybullet_moments(urdf)["thigh_fr"] == 0.0)  # PyBullet's "Bad inertia tensor"
    prepared = prepare_urdf(raw, urdf.parent).text
    simulated = _pybullet_moments(prepared)
    model = pin.buildModelFromXML(prepared)
    for link in ("thigh_fr", "shank_fr", "abduct_fr"):
        frame = model.frames[model.getFrameId(link)]
        recorded = np.linalg.eigvalsh(model.inertias[frame.parentJoint].inertia)
        if link == "thigh_fr":  # its joint carries the thigh only
            np.testing.assert_allclose(simulated[link], recorded, rtol=1e-9)
        assert np.all(simulated[link] > 0.0)


@pytest.mark.parametrize(
    "moments", [(0.000407893, 0.001790823, 0.002295285), (0.0, 0.1, 1.0), (1.0, 2.0, 10.0)]
)
def test_physical_inertia_is_the_nearest_rigid_body_in_the_same_axes(
    moments: tuple[float, float, float]
) -> None:
    rng = np.random.default_rng(3)
    axes, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    tensor = axes @ np.diag(moments) @ axes.T
    fixed = physical_inertia(tensor)
    assert fixed is not None
    after, vectors = np.linalg.eigh(fixed)
    assert after[2] < after[0] + after[1] and np.all(after > 0.0)
    # the principal axes are kept (up to sign) and each moment moved by d/3 (Euclidean)
    np.testing.assert_allclose(np.abs(vectors.T @ axes), np.eye(3), atol=1e-9)
    d = moments[2] - moments[0] - moments[1]
    np.testing.assert_allclose(after, np.array(moments) + np.array([d, d, -d]) / 3.0,
                               rtol=1e-5, atol=1e-12)
    assert physical_inertia(np.diag([1.0, 2.0, 2.5])) is None  # a rigid body is left alone
