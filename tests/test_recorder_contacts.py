"""Contact truth per limb (recorder/contacts.py): in a steady stance the ``/contacts/*`` wrenches
carry the robot's weight, including what the shanks carry.

Reference: statics. A robot standing still on flat ground is held by the ground alone, so the
vertical forces on all its limbs sum to m·g (m from pinocchio's model of the URDF, not from the
recorder). The stance is held by a stiff joint PD at a pose whose contacts are known: paper16 on
its feet, HyQ on its knees (a kneeling pose in which the lower legs lie on the ground).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from robot_files import GO1, HYQ, robot_file

from legid.model import RobotModel
from recorder.contacts import LimbContacts
from recorder.scenarios import PAPER16_URDF
from recorder.sim import GRAVITY, Simulation

DT = 1e-3  # [s]
SETTLE_S, AVERAGE_S = 1.0, 0.5  # [s] settle on the ground, then average
WEIGHT_TOLERANCE = 0.03  # the target; a steady stance closes far tighter


def _stand(
    urdf: Path, pose: dict[str, float], height: float, gains: tuple[float, float]
) -> tuple[LimbContacts, float, int, float]:
    """Drop the robot at ``height`` with joints held at ``pose`` (name suffix -> rad) by a PD
    with ``gains`` (kp [N·m/rad], kd [N·m·s/rad]); return the contacts, the weight m·g [N], the
    number of steps and the vertical force on the foot links alone at the last step [N]."""
    text = urdf.read_text()
    model = RobotModel.from_urdf(text)
    mass = float(sum(i.mass for i in model.free_flyer_model().inertias))
    n = round((SETTLE_S + AVERAGE_S) / DT)
    with Simulation(text, dt=DT, fixed_base=False, base_position=(0.0, 0.0, height)) as sim:
        sim.add_ground(lateral_friction=1.0)
        q0 = np.array([next((v for k, v in pose.items() if name.endswith(k)), 0.0)
                       for name in sim.joint_names])
        sim.reset_joints(q0)
        contacts = LimbContacts(sim, model.limbs, n)
        kp, kd = gains
        for k in range(n):
            q, dq = sim.joint_state()
            sim.step(kp * (q0 - q) - kd * dq)
            contacts.record(k)
        links = sim.link_names()
        feet_only = sum(sim.contact_wrench(links[limb.foot])[0][2] for limb in model.limbs)
    return contacts, mass * GRAVITY, n, float(feet_only)


def _vertical_sum(contacts: LimbContacts, n: int) -> float:
    rows = slice(round(SETTLE_S / DT), n)
    return float(sum(f[rows, 2] for f in contacts.force.values()).mean())


def test_paper16_stance_carries_the_weight() -> None:
    contacts, weight, n, _ = _stand(
        PAPER16_URDF, {"HFE": 0.4, "KFE": -0.8, "AFE": 0.4}, 1.2, (3000.0, 60.0))
    assert np.all(contacts.base_force == 0.0)
    assert _vertical_sum(contacts, n) == pytest.approx(weight, rel=WEIGHT_TOLERANCE)


def test_hyq_kneeling_counts_the_shanks() -> None:
    # Knees bent 2.4 rad (front legs backwards, hind legs forwards): the lower legs lie on the
    # ground. HyQ's light hip links need soft gains (kd·dt / I < 2).
    pose = {"f_hfe_joint": 1.0, "f_kfe_joint": -2.4, "h_hfe_joint": -1.0, "h_kfe_joint": 2.4}
    contacts, weight, n, feet_only = _stand(robot_file(HYQ), pose, 0.6, (400.0, 8.0))
    rows = slice(round(SETTLE_S / DT), n)
    assert _vertical_sum(contacts, n) == pytest.approx(weight, rel=WEIGHT_TOLERANCE)
    # The lower legs carry most of it: the foot links alone (the old truth) miss it.
    assert feet_only < 0.5 * weight
    assert np.abs(contacts.base_force[rows]).max() == 0.0


def test_base_link_state_matches_the_vectorized_conversion() -> None:
    """``Simulation.base_link_state`` (one row, used by the trot loop) equals ``base_states``."""
    rng = np.random.default_rng(3)
    with Simulation(PAPER16_URDF.read_text(), dt=DT, fixed_base=False,
                    base_position=(0.0, 0.0, 2.0)) as sim:
        rows = []
        for _ in range(50):
            sim.step(rng.normal(0.0, 50.0, len(sim.joint_names)))
            rows.append(sim.base_sample())
        states = sim.base_states(np.array(rows))
        for k in (0, 25, 49):
            position, rotation, velocity, omega = sim.base_link_state(rows[k])
            np.testing.assert_allclose(position, states.position[k], atol=1e-12)
            np.testing.assert_allclose(rotation, states.world_from_base[k], atol=1e-12)
            np.testing.assert_allclose(velocity, states.linear_velocity[k], atol=1e-12)
            np.testing.assert_allclose(omega, states.angular_velocity[k], atol=1e-12)
    assert np.abs(states.angular_velocity).max() > 0.1  # the body did rotate


@pytest.mark.parametrize("urdf", [PAPER16_URDF, GO1, HYQ], ids=["paper16", "go1", "hyq"])
def test_pybullet_simulates_the_mass_pinocchio_reads(urdf: Path) -> None:
    """A root link without ``<inertial>`` (Go1's ``base``) is massless for pinocchio; PyBullet
    would give it 1 kg, and every contact truth would then carry 1 kg too much."""
    text = robot_file(urdf).read_text()
    mass = float(sum(i.mass for i in RobotModel.from_urdf(text).free_flyer_model().inertias))
    with Simulation(text, dt=DT, fixed_base=False) as sim:
        assert sim.total_mass() == pytest.approx(mass, abs=1e-5)
