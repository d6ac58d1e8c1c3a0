"""Wheeled legs and feet without a collision sphere trot (issue 15 leftovers: Unitree's Go2-W
and B2-W, four joints per leg, the wheel the fourth).

Go2-W's wheels are meshes the shared folder does not hold: each gets a stand-in cylinder sized
from its inertia (``recorder.mesh_standin``), on which the leg stands; before the stand-ins it
stood on the ``*_foot_motor`` cylinders (radius 0.05 m) fixed to the shanks, and the recorder
before that took the wheel's centre for the contact point (5 cm in the ground, a hip limit within
3 s). A leg with nothing to collide with (meshes not found, no mass to size a stand-in from)
cannot stand, which must be said in one line. The expected values come from the URDF (the
cylinders' radii; a solid cylinder's I = m r²/2) and from pinocchio (the robot's weight).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from robot_files import UNITREE, robot_file

from legid.errors import SimulationError
from legid.io import read_recording
from legid.model import RobotModel
from recorder.cli import main as record_cli
from recorder.foot_contact import FootContact, foot_contacts
from recorder.sim import GRAVITY, Simulation
from recorder.urdf_prep import prepare_urdf

GO2W = UNITREE / "go2w_description.urdf"
B2W = UNITREE / "b2w_description.urdf"
MARGIN = 0.006  # [m] PyBullet's collision margin on a cylinder's bounding box (measured 3 mm)


def _wheeled(text: str, radius: float) -> str:
    """Go2-W with every wheel's collision mesh replaced by a cylinder of ``radius`` [m] about
    the wheel's axis (y), the wheel as its 4th joint turns."""
    return re.sub(
        r'(<link name="(?:FL|FR|RL|RR)_foot">.*?<collision>).*?(</collision>)',
        rf'\1<origin rpy="1.5707963267948966 0 0" xyz="0 0 0"/><geometry>'
        rf'<cylinder length="0.04" radius="{radius}"/></geometry>\2',
        text, flags=re.DOTALL)


def _contacts(text: str, folder: Path) -> dict[str, FootContact]:
    prepared = prepare_urdf(text, folder).text
    with Simulation(prepared, dt=1e-3, fixed_base=False, base_position=(0.0, 0.0, 10.0)) as sim:
        sim.add_ground(lateral_friction=1.0)
        return dict(foot_contacts(sim, RobotModel.from_urdf(prepared)))


def test_go2w_stands_on_the_stand_ins_of_its_wheels_when_their_meshes_are_missing() -> None:
    urdf = robot_file(GO2W)
    contacts = _contacts(urdf.read_text(encoding="utf-8"), urdf.parent)
    radius = np.sqrt(2 * 0.0012 / 0.520)  # the URDF's wheel: I_yy = m r²/2, 6.8 cm
    assert sorted(contacts) == ["FL", "FR", "RL", "RR"]
    for limb, contact in contacts.items():
        assert contact.link == f"{limb}_foot" and contact.wheel == f"{limb}_foot_joint"
        assert radius <= contact.radius <= radius + MARGIN


def test_a_wheel_is_a_sphere_on_its_axis_with_the_wheel_radius() -> None:
    urdf = robot_file(GO2W)
    contacts = _contacts(_wheeled(urdf.read_text(encoding="utf-8"), 0.08), urdf.parent)
    for limb, contact in contacts.items():
        assert contact.link == f"{limb}_foot"
        assert contact.wheel == f"{limb}_foot_joint"
        np.testing.assert_allclose(contact.center, 0.0, atol=1e-12)
        assert 0.08 <= contact.radius <= 0.08 + MARGIN


def _trot(tmp_path: Path, urdf: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    out = tmp_path / "trot.mcap"
    code = record_cli(["--urdf", str(urdf), "--scenario", "trot", "--duration", "3.5",
                       "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 0, err  # before: "joint FL_hip_joint reached its limit" within 3 s
    return out


def _weight(urdf: Path) -> float:
    model = RobotModel.from_urdf(urdf.read_text(encoding="utf-8")).free_flyer_model()
    return float(sum(i.mass for i in model.inertias)) * GRAVITY


@pytest.mark.slow
@pytest.mark.parametrize("wheel_radius", [None, 0.08])
def test_go2w_trots_and_its_contacts_carry_the_weight(
    wheel_radius: float | None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = robot_file(GO2W)
    if wheel_radius is not None:  # wheels that touch the ground and could roll
        copy = tmp_path / "go2w_wheels.urdf"
        copy.write_text(_wheeled(urdf.read_text(encoding="utf-8"), wheel_radius),
                        encoding="utf-8")
        urdf = copy
    recording = read_recording(_trot(tmp_path, urdf, capsys))
    total = sum(w.force[:, 2] for w in recording.contacts.values())
    assert abs(float(np.mean(total)) / _weight(urdf) - 1.0) < 0.03
    q = recording.joints.position
    wheels = [i for i, name in enumerate(recording.joints.names) if name.endswith("foot_joint")]
    assert len(wheels) == 4 and q is not None
    assert np.max(np.abs(q[:, wheels])) < 1.0  # held near their standing angle, not spun


def test_a_leg_with_nothing_to_collide_with_cannot_stand_and_says_so_in_one_line() -> None:
    """B2-W's shank and wheel of one leg are meshes only; without their meshes and without
    mass (nothing to size a stand-in from) that leg touches nothing."""
    urdf = robot_file(B2W)
    text = urdf.read_text(encoding="utf-8")
    for link in ("FL_calf", "FL_foot"):
        text = re.sub(rf'(<link name="{link}">\s*)<inertial>.*?</inertial>', r"\1", text,
                      flags=re.DOTALL)
    with pytest.raises(SimulationError) as caught:
        _contacts(text, urdf.parent)
    message = str(caught.value)
    assert "\n" not in message and message.startswith("leg FL: none of the links")
    assert "collides with anything" in message and "--mesh-path" in message
