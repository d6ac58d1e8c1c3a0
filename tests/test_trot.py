"""Tests of the ``trot`` scenario (recorder/gait.py, recorder/scenarios.py, recorder/sim.py).

References: Newton's law for the whole robot (the ground impulse Σ∫F dt equals the change of
linear momentum plus the weight's impulse; centre of mass from pinocchio, not from the recorder),
the standing equilibrium (the feet carry the weight), and the log read back by ``legid.io``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from legid import io
from legid.errors import UsageError
from legid.model import RobotModel
from recorder.cli import main as record_main
from recorder.gait import TrotParameters, parse_stand_pose
from recorder.scenarios import ScenarioConfig, SimulationResult, simulate
from recorder.sim import GRAVITY

PAPER16_MASS = 136.68  # [kg] the sum of the URDF's link masses (docs/recorder.md)
DURATION_S = 3.0  # [s] 1 s standing, then 2 s of ramped-in trot: a few seconds of simulation
DT = 1e-3  # [s]
# Momentum balance: the COM velocity at the ends comes from a central difference over ±5 ms of
# the COM positions (O(h²) with the ~1 m/s² COM accelerations of a trot: ~1e-5 m/s, 0.002 N·s),
# and the impulse sums the per-step contact forces exactly as the simulator applied them; the
# PyBullet contact solver's residual penetration correction adds about 0.1 % of the weight's
# impulse. 1 % of the weight's impulse (≈ 40 N·s over 3 s) bounds both with margin, and is far
# below the ~2·m·v ≈ 80 N·s a wrong sign on the friction terms produces.
IMPULSE_TOLERANCE = 0.01


@pytest.fixture(scope="module")
def trot() -> SimulationResult:
    return simulate(ScenarioConfig(scenario="trot", profile="ideal", duration_s=DURATION_S))


def test_trot_stays_up_and_level(trot: SimulationResult) -> None:
    z = trot.base_pose.translation[:, 2]
    height = float(z[0])
    assert np.all(np.abs(z - height) < 0.05 * height)
    rot = trot.prescribed_rotation  # the base's actual orientation in trot
    tilt = np.degrees(np.arccos(np.clip(rot[:, 2, 2], -1.0, 1.0)))
    assert tilt.max() < 5.0
    # It walks: forward speed 0.3 m/s ramped in over 1.5 s from t = 1 s.
    assert trot.base_pose.translation[-1, 0] > 0.1


def test_feet_carry_the_weight_when_standing(trot: SimulationResult) -> None:
    rows = slice(500, 1000)  # standing, after the initial settling
    total = sum(w.force[rows, 2] for w in trot.contacts.values())
    assert total.mean() == pytest.approx(PAPER16_MASS * GRAVITY, rel=0.01)
    for wrench in trot.contacts.values():
        assert wrench.frame_id == "world"
        assert wrench.force[rows, 2].mean() > 0.15 * PAPER16_MASS * GRAVITY


def test_swing_feet_are_unloaded(trot: SimulationResult) -> None:
    for wrench in trot.contacts.values():
        late = wrench.force[2000:, 2]
        assert (late == 0.0).mean() > 0.2  # each foot spends part of every cycle in the air


def test_ground_impulse_equals_momentum_change(trot: SimulationResult) -> None:
    model = RobotModel.from_urdf(trot.urdf)
    free = model.free_flyer_model()
    data = free.createData()
    mass = float(sum(i.mass for i in free.inertias))
    assert mass == pytest.approx(PAPER16_MASS, abs=1e-9)

    def com(k: int) -> np.ndarray:
        qp = pin.neutral(free)
        qp[:3] = trot.base_pose.translation[k]
        qp[3:7] = trot.base_pose.rotation_xyzw[k]
        for j, name in enumerate(trot.joints.names):
            qp[free.joints[free.getJointId(name)].idx_q] = trot.q[k, j]
        return np.array(pin.centerOfMass(free, data, qp))

    def velocity(k: int) -> np.ndarray:
        return (com(k + 5) - com(k - 5)) / (10 * DT)

    first, last = 5, trot.q.shape[0] - 6
    impulse = sum(w.force[first:last].sum(axis=0) * DT for w in trot.contacts.values())
    expected = mass * (velocity(last) - velocity(first)) + np.array(
        [0.0, 0.0, mass * GRAVITY * (last - first) * DT]
    )
    weight_impulse = mass * GRAVITY * (last - first) * DT
    assert np.abs(impulse - expected).max() < IMPULSE_TOLERANCE * weight_impulse


def test_record_writes_contacts_and_realistic_by_default(tmp_path: Path) -> None:
    out = tmp_path / "trot.mcap"
    assert record_main(["--scenario", "trot", "--duration", "1.2", "--out", str(out),
                        "--quiet"]) == 0
    recording = io.read_recording(out)
    assert recording.metadata["scenario"] == "trot"
    assert recording.metadata["sensor_profile"] == "realistic"
    feet = {limb.foot for limb in RobotModel.from_urdf(recording.urdf or "").limbs}
    assert set(recording.contacts) == feet
    for wrench in recording.contacts.values():
        assert wrench.t_ns.shape == recording.joints.t_ns.shape


def test_same_seed_same_trot() -> None:
    config = ScenarioConfig(scenario="trot", profile="realistic", duration_s=0.3, seed=4)
    a, b = simulate(config), simulate(config)
    np.testing.assert_array_equal(a.joints.position, b.joints.position)
    np.testing.assert_array_equal(a.contacts["LF_FOOT"].force, b.contacts["LF_FOOT"].force)


def test_stand_pose_option_fixes_joints() -> None:
    names = ("LF_HAA", "LF_KFE", "RF_KFE")
    assert parse_stand_pose("KFE=-1.2;LF_HAA=0.1", names) == {
        "LF_KFE": -1.2, "RF_KFE": -1.2, "LF_HAA": 0.1
    }
    with pytest.raises(UsageError, match="matches no joint"):
        parse_stand_pose("XYZ=1", names)
    with pytest.raises(UsageError, match="duty"):
        TrotParameters(duty=0.4).validate()


def test_gait_options_override_the_derived_gait() -> None:
    """None fields scale with the leg by dynamic similarity (equal Froude number v²/(gL) and
    period·√(g/L)); a given value is kept as is."""
    from recorder.gait import derive_gait

    short, long = derive_gait(TrotParameters(), 0.4), derive_gait(TrotParameters(), 1.6)
    assert long.period_s == pytest.approx(2.0 * short.period_s)
    assert (long.speed_m_s or 0.0) ** 2 / 1.6 == pytest.approx((short.speed_m_s or 0.0) ** 2 / 0.4)
    assert long.step_height_m == pytest.approx(4.0 * (short.step_height_m or 0.0))
    fixed = derive_gait(TrotParameters(period_s=0.5, speed_m_s=0.0, step_height_m=0.02), 1.6)
    assert (fixed.period_s, fixed.speed_m_s, fixed.step_height_m) == (0.5, 0.0, 0.02)
