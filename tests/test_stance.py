"""The standing pose derived from a robot's kinematics (recorder/stance.py).

Reference: PyBullet's own forward kinematics (not pinocchio's, which the IK uses): with the base
level at the returned height and the joints at the returned angles, every foot's lowest point
(its collision sphere's centre minus the radius) is on the ground, straight below its hip, and
every joint is inside its limits.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from robot_files import A1, ALIENGO, ANYMAL_B, GO1, HYQ, MINI_CHEETAH, SOLO12, robot_file

from legid.model import RobotModel
from recorder import stance
from recorder.scenarios import PAPER16_URDF
from recorder.sim import GRAVITY, Simulation


@pytest.mark.parametrize(
    "urdf", [PAPER16_URDF, A1, GO1, ALIENGO, MINI_CHEETAH, ANYMAL_B, HYQ, SOLO12],
    ids=["paper16", "a1", "go1", "aliengo", "mini_cheetah", "anymal", "hyq", "solo12"])
def test_standing_pose_puts_the_feet_on_the_ground(urdf: Path) -> None:
    text = robot_file(urdf).read_text()
    model = RobotModel.from_urdf(text)
    free = stance.free_flyer(model, GRAVITY)
    legs = stance.legs(model, free)
    with Simulation(text, dt=1e-3, fixed_base=True, base_position=(0.0, 0.0, 0.0)) as sim:
        names, lower, upper = sim.joint_names, sim.lower, sim.upper
        joints = stance.JointMap(free, names)
        q, height, _ = stance.standing_pose(free, legs, joints, names, lower, upper, 0.75)
        limited = upper > lower
        assert np.all((q[limited] >= lower[limited]) & (q[limited] <= upper[limited]))
        sim.reset_joints(q)
        links = sim.link_names()
        for limb, leg in zip(model.limbs, legs, strict=True):
            origin, rot = sim.link_pose(links[limb.foot])
            sphere = model.foot_sphere(limb.name)
            lowest = origin + rot @ sphere.center - [0.0, 0.0, sphere.radius]
            assert lowest[2] == pytest.approx(-height, abs=1e-3)  # on the ground
            assert lowest[0] == pytest.approx(leg.hip[0], abs=1e-3)  # below the hip
    assert 0.4 * legs[0].length <= height <= 0.75 * max(leg.length for leg in legs) + 1e-9
