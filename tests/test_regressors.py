"""Tests of legid.regressors against whole-body pinocchio dynamics and published references.

References: pinocchio's floating-base RNEA, CRBA and Coriolis matrix of the *whole* robot (not
the reduced limb model the code uses), a trajectory integrated here with RK4, and the PUMA 560
torques of SymPyBotics / Corke's Robotics Toolbox.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from robot_files import shared_names

from legid.base_parameters import structural_base_parameters
from legid.errors import ModelError, SignalError
from legid.friction import FrictionModel
from legid.model import RobotModel
from legid.regressors import BaseMotion, LimbRegressor, window_boundaries

ROOT = Path(__file__).resolve().parents[1]
EXTERNAL = Path(__file__).resolve().parents[2] / "shared" / "external"
PAPER16 = ROOT / "recorder" / "robots" / "paper16.urdf"
# Exact algebra in float64 on torques of O(10) N·m: a few hundred ulps.
ROUND_OFF = 1e-9
# The ∂T/∂q columns are 4th-order central differences (step 1e-3): ~1e-12 relative.
FINITE_DIFFERENCE = 1e-9
ALL_TERMS = FrictionModel(viscous=True, coulomb=True, offset=True, armature=True)
FRICTION = {"fv": 0.7, "fc": 1.3, "fo": -0.2, "ia": 0.04}


def _paper16_text(imu_rpy: str = "0.3 -0.2 0.5") -> str:
    if not PAPER16.exists():
        pytest.skip("recorder/robots/paper16.urdf not generated yet")
    text = PAPER16.read_text()
    old = '<origin xyz="0.1 0 0.05" rpy="0 0 0"/>'
    assert old in text, "paper16's IMU origin changed; update this test"
    return text.replace(old, f'<origin xyz="0.1 0 0.05" rpy="{imu_rpy}"/>')


def _with_truth(reg: LimbRegressor) -> np.ndarray:
    truth = dict(reg.model.standard_parameters())
    for joint in reg.limb.joints:
        truth.update({f"{joint}.{k}": v for k, v in FRICTION.items()})
    return reg.true_parameters(truth)


def _imu_reading(model: RobotModel, w: np.ndarray, dw: np.ndarray, f_origin: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gyro, ω̇ and specific force an IMU at the model's IMU pose reads (IMU frame)."""
    rot, r = model.imu_rotation_in_base, model.imu_position_in_base
    f_imu = f_origin + np.cross(dw, r) + np.cross(w, np.cross(w, r))
    return rot.T @ w, rot.T @ dw, rot.T @ f_imu


def _whole_body_samples(model: RobotModel, n: int, seed: int):
    """Random whole-body states, the full floating-base RNEA with gravity, and IMU readings."""
    full = model.free_flyer_model()
    full.armature[6:] = FRICTION["ia"]
    data = full.createData()
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        q = pin.randomConfiguration(full, -3 * np.ones(full.nq), 3 * np.ones(full.nq))
        v, a = rng.normal(0, 2, full.nv), rng.normal(0, 5, full.nv)
        tau = pin.rnea(full, data, q, v, a).copy()
        world_from_base = pin.Quaternion(q[3:7]).normalized().matrix()
        w, dw = v[3:6], a[3:6]
        accel = a[:3] + np.cross(w, v[:3])  # classical acceleration of the base origin
        f_origin = accel - world_from_base.T @ full.gravity.linear
        rows.append((q, v, a, tau, *_imu_reading(model, w, dw, f_origin)))
    return full, rows


def _limb_arrays(full: pin.Model, rows, joints):
    ids = [full.getJointId(j) for j in joints]
    iv = [full.joints[j].idx_v for j in ids]

    def angle(q: np.ndarray, j: int) -> float:
        jm = full.joints[j]
        return float(np.arctan2(q[jm.idx_q + 1], q[jm.idx_q]) if jm.nq == 2 else q[jm.idx_q])

    q = np.array([[angle(r[0], j) for j in ids] for r in rows])
    dq = np.array([r[1][iv] for r in rows])
    ddq = np.array([r[2][iv] for r in rows])
    tau = np.array([r[3][iv] for r in rows])
    base = BaseMotion(np.array([r[4] for r in rows]), np.array([r[5] for r in rows]),
                      np.array([r[6] for r in rows]))
    return q, dq, ddq, tau, base


def _friction(dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    return FRICTION["fv"] * dq + FRICTION["fc"] * np.sign(dq) + FRICTION["fo"]


def test_limb_rows_equal_whole_body_floating_base_rnea() -> None:
    """Every limb of paper16 (IMU offset and rotated), random moving base, friction, armature."""
    model = RobotModel.from_urdf(_paper16_text())
    full, rows = _whole_body_samples(model, 25, seed=1)
    for limb in model.limbs:
        reg = LimbRegressor(model, limb.name, friction=ALL_TERMS)
        q, dq, ddq, tau, base = _limb_arrays(full, rows, limb.joints)
        H = reg.inverse_dynamics(q, dq, ddq, base)
        expected = tau + _friction(dq, ddq)  # armature is in pinocchio's RNEA already
        np.testing.assert_allclose(H @ _with_truth(reg), expected, rtol=0, atol=ROUND_OFF)


def test_continuous_joints_of_go2w_match_whole_body_rnea() -> None:
    path = EXTERNAL / "unitree-urdfs" / "go2w_description.urdf"
    if not path.exists():
        pytest.skip("shared/external absent")
    model = RobotModel.from_urdf_file(path)
    full, rows = _whole_body_samples(model, 10, seed=2)
    reg = LimbRegressor(model, "FL", friction=ALL_TERMS)
    q, dq, ddq, tau, base = _limb_arrays(full, rows, reg.limb.joints)
    H = reg.inverse_dynamics(q, dq, ddq, base)
    np.testing.assert_allclose(H @ _with_truth(reg), tau + _friction(dq, ddq), atol=ROUND_OFF)


def test_no_rotation_variant_drops_gyro_terms_only() -> None:
    model = RobotModel.from_urdf(_paper16_text())
    full, rows = _whole_body_samples(model, 8, seed=3)
    q, dq, ddq, _, base = _limb_arrays(full, rows, model.limb("LF").joints)
    plain = LimbRegressor(model, "LF", rotation=False)
    still = BaseMotion(np.zeros_like(base.angular_velocity), np.zeros_like(base.angular_velocity),
                       base.specific_force)
    # Without rotation the IMU's specific force is used as the origin's (no lever arm).
    reference = LimbRegressor(RobotModel.from_urdf(_paper16_text()), "LF")
    np.testing.assert_allclose(
        plain.inverse_dynamics(q, dq, ddq, base),
        reference.inverse_dynamics(q, dq, ddq, still), atol=ROUND_OFF)
    assert not np.allclose(plain.inverse_dynamics(q, dq, ddq, base),
                           reference.inverse_dynamics(q, dq, ddq, base))


def test_momentum_equals_mass_matrix_times_velocity() -> None:
    """Rows of M(q) ν of the whole free-flyer robot with ν = (0, ω, q̇) (1e-12 relative)."""
    model = RobotModel.from_urdf(_paper16_text())
    full, rows = _whole_body_samples(model, 10, seed=4)
    data = full.createData()
    reg = LimbRegressor(model, "RH", friction=ALL_TERMS)
    q, dq, _, _, base = _limb_arrays(full, rows, reg.limb.joints)
    iv = [full.joints[full.getJointId(j)].idx_v for j in reg.limb.joints]
    expected = []
    for r in rows:
        nu = r[1].copy()
        nu[:3] = 0.0
        mass = pin.crba(full, data, r[0])
        mass = np.triu(mass) + np.triu(mass, 1).T
        expected.append((mass @ nu)[iv])
    got = reg.momentum(q, dq, base) @ _with_truth(reg)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(got, np.array(expected), rtol=0, atol=1e-12 * scale)


def test_lagrangian_gradient_equals_coriolis_transpose_minus_gravity() -> None:
    """∂L/∂q = (Cᵀ ν)_limb − G_limb with pinocchio's Coriolis matrix (Ṁ = C + Cᵀ) and the
    generalized gravity under the specific force at the base origin."""
    model = RobotModel.from_urdf(_paper16_text())
    full, rows = _whole_body_samples(model, 10, seed=5)
    data = full.createData()
    reg = LimbRegressor(model, "LF")
    q, dq, _, _, base = _limb_arrays(full, rows, reg.limb.joints)
    _, _, f_origin = reg.base_in_base_frame(base)
    iv = [full.joints[full.getJointId(j)].idx_v for j in reg.limb.joints]
    expected = []
    for r, f in zip(rows, f_origin, strict=True):
        qb = r[0].copy()
        qb[:7] = [0, 0, 0, 0, 0, 0, 1]
        nu = r[1].copy()
        nu[:3] = 0.0
        coriolis = pin.computeCoriolisMatrix(full, data, qb, nu)
        full.gravity = pin.Motion(-f, np.zeros(3))
        gravity = pin.computeGeneralizedGravity(full, data, qb)
        expected.append((coriolis.T @ nu - gravity)[iv])
    got = reg.lagrangian_gradient(q, dq, base) @ reg.true_parameters()
    scale = np.abs(expected).max()
    np.testing.assert_allclose(got, np.array(expected), rtol=0, atol=FINITE_DIFFERENCE * scale)


def _simulate_hung_limb(reg: LimbRegressor, dt: float, duration: float):
    """RK4 of one limb on a prescribed moving body (pinocchio ABA of the whole free-flyer robot
    with the base acceleration imposed), returning samples and the true momentum (M ν)_limb."""
    model = reg.model
    full = model.free_flyer_model()
    full.gravity = pin.Motion.Zero()
    full.armature[6:] = FRICTION["ia"]
    data = full.createData()
    ids = [full.getJointId(j) for j in reg.limb.joints]
    iv = np.array([full.joints[j].idx_v for j in ids])
    iq = np.array([full.joints[j].idx_q for j in ids])
    q_full = pin.neutral(full)

    def body(t: float):  # prescribed ω, ω̇, specific force at the origin (base frame)
        w = np.array([0.6 * np.sin(2.1 * t), 0.4 * np.cos(1.3 * t), 0.5 * np.sin(0.7 * t + 1)])
        dw = np.array([1.26 * np.cos(2.1 * t), -0.52 * np.sin(1.3 * t), 0.35 * np.cos(0.7 * t + 1)])
        f = np.array([1.5 * np.sin(3.0 * t), -0.8 * np.cos(2.0 * t), 9.81 + 2.0 * np.sin(1.7 * t)])
        return w, dw, f

    def torque(t: float) -> np.ndarray:
        k = np.arange(1, len(ids) + 1)
        return 8.0 / k * np.sin(2.0 * k * t + 0.3 * k) + 0.5

    def accel(t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        w, dw, f = body(t)
        q_full[iq] = x
        nu = np.zeros(full.nv)
        nu[3:6], nu[iv] = w, v
        base_acc = np.zeros(full.nv)
        base_acc[:3], base_acc[3:6] = f, dw
        bias = pin.rnea(full, data, q_full, nu, base_acc)[iv]
        mass = pin.crba(full, data, q_full)
        mass = np.triu(mass) + np.triu(mass, 1).T
        rhs = torque(t) - FRICTION["fv"] * v - FRICTION["fo"] - bias
        return np.linalg.solve(mass[np.ix_(iv, iv)], rhs)

    n = round(duration / dt) + 1
    x, v = np.array([0.2, 0.3, -0.5, 0.4]), np.array([0.5, -0.4, 0.3, 0.8])
    out = {k: [] for k in ("t", "q", "dq", "tau", "w", "dw", "f", "p")}
    for i in range(n):
        t = i * dt
        w, dw, f = body(t)
        q_full[iq] = x
        nu = np.zeros(full.nv)
        nu[3:6], nu[iv] = w, v
        mass = pin.crba(full, data, q_full)
        mass = np.triu(mass) + np.triu(mass, 1).T
        for key, value in zip(out, (t, x, v, torque(t), w, dw, f, (mass @ nu)[iv]), strict=True):
            out[key].append(np.copy(value))
        k1x, k1v = v, accel(t, x, v)
        k2x, k2v = v + dt / 2 * k1v, accel(t + dt / 2, x + dt / 2 * k1x, v + dt / 2 * k1v)
        k3x, k3v = v + dt / 2 * k2v, accel(t + dt / 2, x + dt / 2 * k2x, v + dt / 2 * k2v)
        k4x, k4v = v + dt * k3v, accel(t + dt, x + dt * k3x, v + dt * k3v)
        x = x + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    arrays = {k: np.array(v_) for k, v_ in out.items()}
    rot, r = model.imu_rotation_in_base, model.imu_position_in_base
    w, dw, f = arrays["w"], arrays["dw"], arrays["f"]
    f_imu = f + np.cross(dw, r) + np.cross(w, np.cross(w, r))
    arrays["base"] = BaseMotion(w @ rot, dw @ rot, f_imu @ rot)  # (rotᵀ x)ᵀ = xᵀ rot
    return arrays


def test_acceleration_free_identity_closes_to_the_trapezoid_error() -> None:
    """K δ − ∫τ equals the trapezoid's Euler–Maclaurin error −h²/12 (ġ(t) − ġ(t0)) of the
    integrand g = ṗ + f_v q̇ (p the momentum from pinocchio's CRBA; ∫f_v q̇ = f_v Δq is exact
    in K while ∫τ is a trapezoid, so the viscous term adds its own error); halving h divides it
    by 4."""
    model = RobotModel.from_urdf(_paper16_text())
    friction = FrictionModel(viscous=True, coulomb=False, offset=True, armature=True)
    reg = LimbRegressor(model, "LF", friction=friction)
    delta = _with_truth(reg)
    sim = _simulate_hung_limb(reg, dt=2.5e-4, duration=0.6)
    residuals = []
    for stride in (4, 2):
        s = slice(None, None, stride)
        h = 2.5e-4 * stride
        t, p = sim["t"][s], sim["p"][s] + FRICTION["fv"] * sim["q"][s]
        K, Y = reg.acceleration_free(t, sim["q"][s], sim["dq"][s], sim["tau"][s],
                                     sim["base"].take(s), window_s=0.2)
        residual = K @ delta - Y  # row r <-> sample r + 1
        p_ddot = np.full_like(p, np.nan)
        p_ddot[1:-1] = (p[2:] - 2 * p[1:-1] + p[:-2]) / h**2
        bounds = window_boundaries(t, 0.2)
        start = np.repeat(bounds[:-1], np.diff(bounds))  # window start of each row
        predicted = -(h**2) / 12 * (p_ddot[1:] - p_ddot[start])
        ok = np.isfinite(predicted).all(axis=1) & (start > 0)
        assert np.abs(predicted[ok]).max() > 0
        # The leading error term explains the residual to within its own O(h⁴) remainder.
        np.testing.assert_allclose(residual[ok], predicted[ok], rtol=0,
                                   atol=0.05 * np.abs(predicted[ok]).max())
        residuals.append(np.abs(residual).max())
    assert 3.0 < residuals[0] / residuals[1] < 5.0


def test_chunked_iterators_equal_the_whole() -> None:
    model = RobotModel.from_urdf(_paper16_text())
    reg = LimbRegressor(model, "LF", friction=ALL_TERMS)
    rng = np.random.default_rng(6)
    n = 101
    q, dq, ddq, tau = (rng.normal(size=(n, 4)) for _ in range(4))
    base = BaseMotion(*(rng.normal(size=(n, 3)) for _ in range(3)))
    whole = reg.inverse_dynamics(q, dq, ddq, base)
    parts = list(reg.iter_inverse_dynamics(q, dq, ddq, base, chunk=16))
    assert len(parts) == 7
    np.testing.assert_array_equal(np.concatenate([p for _, p in parts]), whole)
    t = np.arange(n) * 1e-3
    K, Y = reg.acceleration_free(t, q, dq, tau, base, window_s=0.01)
    chunks = list(reg.iter_acceleration_free(t, q, dq, tau, base, window_s=0.01, chunk=25))
    assert len(chunks) > 1
    np.testing.assert_allclose(np.concatenate([c[1] for c in chunks]), K, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.concatenate([c[2] for c in chunks]), Y, rtol=0, atol=1e-15)
    assert K.shape == (n - 1, 4, reg.n_parameters)


def test_window_boundaries_and_friction_columns_of_the_integral_form() -> None:
    t = np.arange(11) * 0.1
    np.testing.assert_array_equal(window_boundaries(t, 0.3), [0, 3, 6, 9, 10])
    model = RobotModel.from_urdf(_paper16_text())
    reg = LimbRegressor(model, "LF", friction=ALL_TERMS)
    rng = np.random.default_rng(7)
    q, dq = rng.normal(size=(11, 4)), rng.normal(size=(11, 4))
    K, Y = reg.acceleration_free(t, q, dq, np.ones((11, 4)), BaseMotion.fixed(11), window_s=0.3)
    names = reg.parameter_names
    fv, fo, ia = (names.index(f"LF_HFE.{s}") for s in ("fv", "fo", "ia"))
    # Row 4 is sample 5, in the window starting at sample 3: exact integrals of q̇, 1 and q̈.
    assert K[4, 1, fv] == pytest.approx(q[5, 1] - q[3, 1], abs=1e-15)
    assert K[4, 1, fo] == pytest.approx(0.2, abs=1e-12)
    assert K[4, 1, ia] == pytest.approx(dq[5, 1] - dq[3, 1], abs=1e-15)
    assert Y[4, 1] == pytest.approx(0.2, abs=1e-12)
    assert K[4, 0, fv] == 0.0


def test_bad_shapes_and_missing_truth_raise() -> None:
    model = RobotModel.from_urdf(_paper16_text())
    reg = LimbRegressor(model, "LF")
    with pytest.raises(SignalError, match=r"expected q of shape"):
        reg.inverse_dynamics(np.zeros((5, 3)), np.zeros((5, 3)), np.zeros((5, 3)),
                             BaseMotion.fixed(5))
    with pytest.raises(SignalError, match="base-motion samples"):
        reg.momentum(np.zeros((5, 4)), np.zeros((5, 4)), BaseMotion.fixed(4))
    with pytest.raises(ModelError, match="lack"):
        reg.true_parameters({"LF_HIP.m": 1.0})


# ---------------------------------------------------------------------- PUMA 560
def _num(x: float) -> str:
    return repr(float(x))


def _puma560() -> tuple[dict, str]:
    """The reference data and a URDF of the arm built from its standard DH table.

    URDF link i is DH frame i−1 turned by θ_i; DH frame i sits at Tz(d_i) Tx(a_i) Rx(α_i) in it.
    """
    path = EXTERNAL / "puma560" / "puma560_reference.json"
    if not path.exists():
        pytest.skip("shared/external/puma560 absent")
    ref = json.loads(path.read_text())
    params = np.reshape(ref["dynparm_test"], (6, 10))
    parts = ['<robot name="puma560"><link name="base"/>']
    previous = (0.0, 0.0, 0.0)  # alpha, a, d of the previous link (frame 0 = base)
    for i, (alpha, a, d) in enumerate(ref["dh_standard_alpha_a_d"]):
        lxx, lxy, lxz, lyy, lyz, lzz, lx, ly, lz, m = params[i]
        # Inertia about DH frame i's origin -> about the COM (same axes, rotated by Rx(α)).
        c = np.array([lx, ly, lz]) / m if m > 0 else np.zeros(3)
        about_origin = np.array([[lxx, lxy, lxz], [lxy, lyy, lyz], [lxz, lyz, lzz]])
        ii = about_origin - m * (c @ c * np.eye(3) - np.outer(c, c))
        com = np.array([a, 0, d]) + _rot_x(alpha) @ c
        pa, aa, da = previous
        parent = "base" if i == 0 else f"link{i}"
        parts.append(
            f'<link name="link{i + 1}"><inertial>'
            f'<origin xyz="{_num(com[0])} {_num(com[1])} {_num(com[2])}" rpy="{_num(alpha)} 0 0"/>'
            f'<mass value="{_num(m)}"/><inertia ixx="{_num(ii[0, 0])}" ixy="{_num(ii[0, 1])}" '
            f'ixz="{_num(ii[0, 2])}" iyy="{_num(ii[1, 1])}" iyz="{_num(ii[1, 2])}" '
            f'izz="{_num(ii[2, 2])}"/></inertial></link>'
            f'<joint name="j{i + 1}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link{i + 1}"/><origin xyz="{_num(aa)} 0 {_num(da)}" '
            f'rpy="{_num(pa)} 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="-10" upper="10" effort="100" velocity="10"/></joint>'
        )
        previous = (alpha, a, d)
    parts.append("</robot>")
    return ref, "".join(parts)


def _rot_x(alpha: float) -> np.ndarray:
    return np.array([[1, 0, 0], [0, np.cos(alpha), -np.sin(alpha)],
                     [0, np.sin(alpha), np.cos(alpha)]])


def _sympybotics_to_joint_frame(ref: dict, key: str) -> np.ndarray:
    """SymPyBotics' per-link [Lxx Lxy Lxz Lyy Lyz Lzz lx ly lz m] about DH frame i -> our
    standard vector about the URDF joint frame (a linear map, valid for any values)."""
    out = []
    for (alpha, a, d), row in zip(ref["dh_standard_alpha_a_d"], np.reshape(ref[key], (6, 10)),
                                  strict=True):
        lxx, lxy, lxz, lyy, lyz, lzz, lx, ly, lz, m = row
        rot, p = _rot_x(alpha), np.array([a, 0.0, d])
        h = rot @ np.array([lx, ly, lz])  # first moment in joint axes, about the DH origin
        about_dh = rot @ np.array([[lxx, lxy, lxz], [lxy, lyy, lyz], [lxz, lyz, lzz]]) @ rot.T
        # Σ m (|p + x|² 1 − (p + x)(p + x)ᵀ): the parallel-axis shift written for moments.
        big = (about_dh + m * (p @ p * np.eye(3) - np.outer(p, p)) + 2 * (p @ h) * np.eye(3)
               - np.outer(p, h) - np.outer(h, p))
        first = h + m * p
        out.append([m, *first, big[0, 0], big[0, 1], big[1, 1], big[0, 2], big[1, 2], big[2, 2]])
    return np.concatenate(out)


def test_puma560_regressor_reproduces_the_reference_torques() -> None:
    ref, urdf = _puma560()
    model = RobotModel.from_urdf(urdf)
    reg = LimbRegressor(model, model.limbs[0].name, friction=FrictionModel(False, False),
                        rotation=False)
    q, dq, ddq = (np.array([ref[k]]) for k in ("q_test", "dq_test", "ddq_test"))
    base = BaseMotion.fixed(1, -np.array(ref["gravity"]))
    H = reg.inverse_dynamics(q, dq, ddq, base)[0]
    # Reference values are printed with 15 significant digits.
    np.testing.assert_allclose(H @ reg.true_parameters(), np.ravel(ref["tau_pcorke"]),
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(H @ _sympybotics_to_joint_frame(ref, "dynparm_test"),
                               np.ravel(ref["tau_pcorke"]), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(H @ _sympybotics_to_joint_frame(ref, "dynparm_test2"),
                               np.ravel(ref["tau_assrt2"]), rtol=1e-9, atol=1e-12)


def test_puma560_has_36_base_inertial_parameters() -> None:
    _, urdf = _puma560()
    model = RobotModel.from_urdf(urdf)
    reg = LimbRegressor(model, model.limbs[0].name, friction=FrictionModel(False, False),
                        rotation=False)
    base = structural_base_parameters(reg, moving_base=False)
    assert base.rank == 36


@pytest.mark.parametrize("urdf", ["go1.urdf", "b2w_description.urdf"])
def test_links_and_joints_sharing_names_match_whole_body_rnea(urdf: str) -> None:
    """Joint LF_HAA with child link LF_HAA: the limb reduction crashed ("Several frames match
    the filter"); rows and foot kinematics must equal the whole robot's."""
    path = EXTERNAL / "unitree-urdfs" / urdf
    if not path.exists():
        pytest.skip("shared/external absent")
    model = RobotModel.from_urdf(shared_names(path.read_text(encoding="utf-8"))[0])
    assert {limb.name for limb in model.limbs} == {"FL", "FR", "RL", "RR"}
    full, rows = _whole_body_samples(model, 8, seed=4)
    fixed = model.pinocchio_model
    fixed_data = fixed.createData()
    for limb in model.limbs:
        assert limb.links == limb.joints
        reg = LimbRegressor(model, limb.name, friction=ALL_TERMS)
        assert len(set(reg.parameter_names)) == reg.n_parameters
        q, dq, ddq, tau, base = _limb_arrays(full, rows, limb.joints)
        H = reg.inverse_dynamics(q, dq, ddq, base)
        np.testing.assert_allclose(H @ _with_truth(reg), tau + _friction(dq, ddq),
                                   atol=ROUND_OFF)
        # The foot link shares its name with its fixed joint: the frame is found by type.
        position, _ = reg.foot_kinematics(q)
        foot = fixed.getFrameId(limb.foot, pin.FrameType.BODY)
        for i in range(len(q)):
            qf = pin.neutral(fixed)
            for k, joint in enumerate(limb.joints):
                jm = fixed.joints[fixed.getJointId(joint)]
                if jm.nq == 2:
                    qf[jm.idx_q], qf[jm.idx_q + 1] = np.cos(q[i, k]), np.sin(q[i, k])
                else:
                    qf[jm.idx_q] = q[i, k]
            pin.framesForwardKinematics(fixed, fixed_data, qf)
            np.testing.assert_allclose(position[i], fixed_data.oMf[foot].translation,
                                       atol=ROUND_OFF)
