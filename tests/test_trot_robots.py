"""The trot on other quadrupeds (recorder/stance.py, recorder/gait.py, recorder/trot_control.py).

References: the robot's own URDF through pinocchio (mass, leg length) and Newton's law: over a
trot the mean vertical ground force equals the weight up to m·Δv_z / T, so the contact topics
(every link of every limb, recorder/contacts.py) must average m·g; the base must stay near its
standing height, level, and move forward at the commanded speed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from robot_files import A1, ANYMAL_B, GO1, HYQ, robot_file

from legid.model import RobotModel
from recorder.scenarios import ScenarioConfig, simulate
from recorder.sim import GRAVITY

DURATION_S = 3.0  # [s] 1 s standing, 2 s of trot ramped in over 1.5 s
CONTACT_SUM_TOLERANCE = 0.03  # the target for the contact topics against the weight


@pytest.mark.slow
@pytest.mark.parametrize("urdf", [A1, GO1, ANYMAL_B, HYQ], ids=["a1", "go1", "anymal", "hyq"])
def test_trot_holds_the_body(urdf: Path) -> None:
    path = robot_file(urdf)
    result = simulate(ScenarioConfig(scenario="trot", profile="realistic",
                                     duration_s=DURATION_S, urdf=path))
    model = RobotModel.from_urdf(path.read_text())
    mass = float(sum(i.mass for i in model.free_flyer_model().inertias))
    z = result.base_pose.translation[:, 2]
    height = float(z[500:1000].mean())  # standing, after settling
    assert np.all(np.abs(z - height) < 0.1 * height)
    tilt = np.degrees(np.arccos(np.clip(result.prescribed_rotation[:, 2, 2], -1.0, 1.0)))
    assert tilt.max() < 10.0
    assert result.base_pose.translation[-1, 0] > 0.05  # it walks forward
    total = sum(w.force[:, 2] for w in result.contacts.values())
    assert float(total.mean()) == pytest.approx(mass * GRAVITY, rel=CONTACT_SUM_TOLERANCE)
    late = slice(round(2.0 * result.q.shape[0] / DURATION_S), None)
    for wrench in result.contacts.values():
        assert (wrench.force[late, 2] == 0.0).mean() > 0.15  # every foot lifts
