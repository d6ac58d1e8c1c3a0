"""Generate ``paper16.urdf``: the paper's 16-DoF quadruped (paper §4, Tables I–II).

Run ``python -m recorder.robots.make_paper16`` (or this file) to rewrite ``paper16.urdf`` beside
it; the output is committed. Design choices and their reasons are in ``README.md`` here.

Structure (Table I): a body ``base`` (80.52 kg with the IMU link lumped in) and four limbs
LF, RF, LH, RH of 14.04 kg each; per limb four revolute joints ``<L>_HAA`` (about x), ``<L>_HFE``,
``<L>_KFE``, ``<L>_AFE`` (about y) and the links ``<L>_HIP``, ``<L>_THIGH``, ``<L>_SHANK``,
``<L>_FOOT``. HFE sits ``l1`` below HAA, KFE ``l2`` below HFE, AFE ``l3`` below KFE (the leg
hangs along -z at q = 0). Every inertia is that of a solid box about its centre of mass,
turned by a small rotation so that its products of inertia are non-zero; centres of mass lie off
the leg axis. The right limbs are the mirror images (y -> -y) of the left ones.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from recorder.rotations import rpy_to_matrix

Vec3 = tuple[float, float, float]

TOTAL_MASS = 136.68  # [kg] paper §4
LIMB_MASS = 14.04  # [kg] paper §4
IMU_MASS = 0.05  # [kg] the IMU board; lumped with the base it makes the body 80.52 kg
BODY_MASS = TOTAL_MASS - 4 * LIMB_MASS - IMU_MASS  # [kg] the "base" link itself

L1 = 0.08  # [m] HAA -> HFE, along -z (Table I's l1)
L2 = 0.35  # [m] HFE -> KFE, thigh length (Table I's l2)
L3 = 0.40  # [m] KFE -> AFE, shank length (Table I's l3)
L4 = 0.45  # [m] AFE -> sole, foot length (only for the collision sphere and the visual)
FOOT_RADIUS = 0.03  # [m] collision sphere at the sole

HIP_X = 0.40  # [m] |x| of the HAA joints in the body frame (front +, hind -)
HIP_Y = 0.16  # [m] |y| of the HAA joints (left +, right -)
IMU_XYZ: Vec3 = (0.10, 0.0, 0.05)  # [m] IMU origin in the body frame (forward, up)

LIMBS = ("LF", "RF", "LH", "RH")


@dataclass(frozen=True)
class LinkDesign:
    """One rigid link: a solid box about its COM, turned by ``rpy`` (principal axes off the frame).

    Attributes:
        name: suffix after ``<L>_``.
        mass: [kg].
        com: centre of mass in the link frame [m] (left-limb version).
        box: box edge lengths (x, y, z) [m] that set the principal moments.
        rpy: roll, pitch, yaw [rad] of the principal axes in the link frame.
    """

    name: str
    mass: float
    com: Vec3
    box: Vec3
    rpy: Vec3


@dataclass(frozen=True)
class JointDesign:
    """One revolute joint from the previous link of the limb to ``child``.

    Attributes:
        name: suffix after ``<L>_``; axis: unit axis in the parent frame;
        origin: joint origin in the parent link frame [m] (unused for HAA: the hip position);
        lower, upper: position limits [rad]; effort [N·m]; velocity [rad/s].
    """

    name: str
    axis: Vec3
    origin: Vec3
    lower: float
    upper: float
    effort: float = 150.0
    velocity: float = 20.0


# Limb masses 1.5 + 3.5 + 3.5 + 5.54 = 14.04 kg. The heavy, long foot gives the ankle enough
# gravity stiffness (m4·g·|c4| ≈ 14 N·m) to balance Table II's AFE torque 5.5 ± 5 N·m.
LIMB_LINKS = (
    LinkDesign("HIP", 1.50, (0.012, 0.018, -0.030), (0.10, 0.08, 0.12), (0.12, -0.08, 0.10)),
    LinkDesign("THIGH", 3.50, (0.014, 0.010, -0.160), (0.07, 0.06, 0.38), (0.05, 0.07, -0.09)),
    LinkDesign("SHANK", 3.50, (-0.012, 0.008, -0.180), (0.06, 0.05, 0.42), (-0.06, 0.04, 0.08)),
    LinkDesign("FOOT", 5.54, (0.015, 0.006, -0.260), (0.09, 0.07, 0.40), (0.07, -0.05, 0.06)),
)
# Limits: Table II's motion stays inside each of them by at least 0.7 rad in hang and 0.4 rad
# in shake (default motion), over 60 s (docs/recorder.md).
LIMB_JOINTS = (
    JointDesign("HAA", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), -1.2, 1.2),
    JointDesign("HFE", (0.0, 1.0, 0.0), (0.0, 0.0, -L1), -0.8, 1.8),
    JointDesign("KFE", (0.0, 1.0, 0.0), (0.0, 0.0, -L2), -2.6, 0.3),
    JointDesign("AFE", (0.0, 1.0, 0.0), (0.0, 0.0, -L3), -0.4, 2.6),
)
BODY = LinkDesign(
    "base", BODY_MASS, (0.015, -0.008, 0.012), (0.95, 0.42, 0.26), (0.02, -0.03, 0.04)
)


def box_inertia(link: LinkDesign, *, mirror: bool) -> NDArray[np.float64]:
    """(3, 3) inertia about the COM [kg·m²] in the link frame; ``mirror`` reflects y -> -y."""
    a, b, c = link.box
    principal = link.mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    rot = rpy_to_matrix(np.asarray(link.rpy, dtype=np.float64))
    inertia = rot @ principal @ rot.T
    if mirror:
        s = np.diag([1.0, -1.0, 1.0])
        inertia = s @ inertia @ s
    return 0.5 * (inertia + inertia.T)


def _f(x: float) -> str:
    return f"{x:.12g}"


def _vec(v: Vec3 | NDArray[np.float64]) -> str:
    return " ".join(_f(float(x)) for x in v)


def _inertial(link: LinkDesign, *, mirror: bool) -> str:
    com = np.array(link.com) * (np.array([1.0, -1.0, 1.0]) if mirror else 1.0)
    i = box_inertia(link, mirror=mirror)
    return (
        f'    <inertial>\n      <origin xyz="{_vec(com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{_f(link.mass)}"/>\n'
        f'      <inertia ixx="{_f(i[0, 0])}" ixy="{_f(i[0, 1])}" ixz="{_f(i[0, 2])}" '
        f'iyy="{_f(i[1, 1])}" iyz="{_f(i[1, 2])}" izz="{_f(i[2, 2])}"/>\n    </inertial>\n'
    )


def _segment_visual(length: float, radius: float, color: str) -> str:
    return (
        f'    <visual>\n      <origin xyz="0 0 {_f(-length / 2)}" rpy="0 0 0"/>\n'
        f'      <geometry><cylinder radius="{_f(radius)}" length="{_f(length)}"/></geometry>\n'
        f'      <material name="{color}"/>\n    </visual>\n'
    )


def _link(prefix: str, link: LinkDesign, *, mirror: bool, extra: str = "") -> str:
    inertial = _inertial(link, mirror=mirror)
    return f'  <link name="{prefix}{link.name}">\n{inertial}{extra}  </link>\n'


def _joint(prefix: str, joint: JointDesign, parent: str, child: str, origin: Vec3) -> str:
    return (
        f'  <joint name="{prefix}{joint.name}" type="revolute">\n'
        f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
        f'    <origin xyz="{_vec(origin)}" rpy="0 0 0"/>\n    <axis xyz="{_vec(joint.axis)}"/>\n'
        f'    <limit lower="{_f(joint.lower)}" upper="{_f(joint.upper)}" '
        f'effort="{_f(joint.effort)}" velocity="{_f(joint.velocity)}"/>\n'
        f'    <dynamics damping="0" friction="0"/>\n  </joint>\n'
    )


def limb_urdf(limb: str) -> str:
    """URDF elements (links and joints) of one limb."""
    front = limb[1] == "F"
    left = limb[0] == "L"
    mirror = not left
    prefix = f"{limb}_"
    hip: Vec3 = (HIP_X if front else -HIP_X, HIP_Y if left else -HIP_Y, 0.0)
    visuals = {
        "HIP": _segment_visual(L1, 0.05, "grey"),
        "THIGH": _segment_visual(L2, 0.04, "blue"),
        "SHANK": _segment_visual(L3, 0.035, "blue"),
        "FOOT": _segment_visual(L4, 0.03, "grey")
        + (
            f'    <collision>\n      <origin xyz="0 0 {_f(-L4)}" rpy="0 0 0"/>\n'
            f'      <geometry><sphere radius="{_f(FOOT_RADIUS)}"/></geometry>\n'
            f"    </collision>\n"
        ),
    }
    out = []
    parent = "base"
    for joint, link in zip(LIMB_JOINTS, LIMB_LINKS, strict=True):
        origin = hip if joint.name == "HAA" else joint.origin
        out.append(_joint(prefix, joint, parent, prefix + link.name, origin))
        out.append(_link(prefix, link, mirror=mirror, extra=visuals[link.name]))
        parent = prefix + link.name
    return "".join(out)


def paper16_urdf() -> str:
    """The whole URDF text."""
    a, b, c = BODY.box
    imu = LinkDesign("imu", IMU_MASS, (0.0, 0.0, 0.0), (0.02, 0.02, 0.01), (0.0, 0.0, 0.0))
    body_visual = (
        f'    <visual>\n      <geometry><box size="{_vec((a, b, c))}"/></geometry>\n'
        f'      <material name="grey"/>\n    </visual>\n'
    )
    parts = [
        '<?xml version="1.0"?>\n',
        "<!-- Generated by recorder/robots/make_paper16.py; do not edit by hand. -->\n",
        '<robot name="paper16">\n',
        '  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>\n',
        '  <material name="blue"><color rgba="0.2 0.35 0.7 1"/></material>\n',
        _link("", BODY, mirror=False, extra=body_visual),
        _link("", imu, mirror=False),
        '  <joint name="imu_joint" type="fixed">\n    <parent link="base"/>\n'
        f'    <child link="imu"/>\n    <origin xyz="{_vec(IMU_XYZ)}" rpy="0 0 0"/>\n'
        "  </joint>\n",
    ]
    parts += [limb_urdf(limb) for limb in LIMBS]
    parts.append("</robot>\n")
    return "".join(parts)


def main(argv: list[str] | None = None) -> int:
    """Write the URDF (default: ``paper16.urdf`` beside this script)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("paper16.urdf"))
    args = parser.parse_args(argv)
    args.out.write_text(paper16_urdf(), encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
