"""recorder.joint_friction and the stiction motors of recorder.sim (issue 15 item 1)."""

from __future__ import annotations

import numpy as np

from recorder.joint_friction import coulomb_kick, needs_stiction, scaled_friction, substeps
from recorder.scenarios import PAPER16_URDF
from recorder.sim import Simulation


def _paper16() -> Simulation:
    return Simulation(PAPER16_URDF.read_text(), dt=1e-3, fixed_base=True,
                      urdf_dir=PAPER16_URDF.parent)


def test_paper16_keeps_the_papers_friction_explicit_and_one_step() -> None:
    with _paper16() as sim:
        m = sim.mass_matrix(np.zeros(len(sim.joint_names)))
        moving = sim.moving_mass()
    assert scaled_friction(np.diag(m), moving) == (1.0, 1.0)
    assert substeps(m, 1.0, 1e-3) == 1
    assert not needs_stiction(coulomb_kick(m, np.ones(len(m)), 1e-3))


def test_a_joint_at_rest_sticks_with_the_stiction_motors_and_dithers_without() -> None:
    # Held at rest against gravity plus half the Coulomb friction: a joint with stiction stays,
    # the explicit −fc·sgn(q̇) kicks it back and forth by h·|M⁻¹|·fc every step.
    speeds = {}
    for stiction in (True, False):
        with _paper16() as sim:
            j = len(sim.joint_names)
            q = np.zeros(j)
            sim.reset_joints(q)
            fc = np.ones(j)
            if stiction:
                sim.set_coulomb(fc)
            hold = sim.gravity_torque(q) + 0.5 * fc
            v = np.zeros(j)
            flips = np.zeros(j)
            peak = 0.0
            for _ in range(300):
                sim.step(hold if stiction else hold - fc * np.sign(v))
                v_next = sim.joint_state()[1]
                flips += np.sign(v_next) * np.sign(v) < 0
                v = v_next
                peak = max(peak, float(np.max(np.abs(v))))
            speeds[stiction] = (peak, float(flips.max()) / 300)
    # measured: stiction creeps at most 4e-4 rad/s (PyBullet's iterative solver), explicit
    # friction dithers at 0.054 rad/s with a sign change at 67 % of the steps
    assert speeds[True][0] < 1e-3 < 0.01 < speeds[False][0], speeds
    assert speeds[False][1] > 0.3, speeds
