"""The Franka Emika Panda excitation run of Gaz et al. (2019) as a log-contract MCAP file.

The data (``../shared/external/panda-gaz2019``, from marcocognetti/FrankaEmikaPandaDynModel,
GPL-3.0): time [s], q [rad], q̇ [rad/s] and the joint-torque sensors' readings [N·m] of one
excitation run, 20,544 samples at irregular stamps (~1 kHz). Gaz, Cognetti, Oliva, Robuffo
Giordano, De Luca, "Dynamic Identification of the Franka Emika Panda Robot With Retrieval of
Feasible Parameters Using Penalty-Based Optimization", RA-L 4(4), 2019.

The log: one 7-joint limb on a fixed base, no IMU (gravity along the base's −z), the stamps as
recorded (legid resamples them onto a uniform clock), the measured velocities, the torque
sensors as ``effort``, and a URDF built from the Panda's modified DH table with Gaz et al.'s
feasible parameters p̂ (supplementary Tables VIII–IX) as the links' inertials (only a prior:
legid identifies from the data). No truth: nobody knows the real arm's parameters.

    python examples/panda_gaz2019.py --out panda.mcap
    python examples/panda_gaz2019.py --to 0.75 --out panda_ident.mcap     # first three quarters
    python examples/panda_gaz2019.py --from 0.75 --out panda_valid.mcap   # last quarter
    legid-analyze panda_ident.mcap --json ident.json
    legid-analyze panda_valid.mcap --params ident.json --json valid.json

Run from the repository (``PYTHONPATH=.``) with legid's environment.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
DATA = Path(__file__).resolve().parents[2] / "shared" / "external" / "panda-gaz2019"
N_JOINTS = 7
JOINT_NAMES = tuple(f"panda_joint{i}" for i in range(1, N_JOINTS + 1))

#: Craig (modified) DH of the Panda, (a_{i-1}, d_i, α_{i-1}) per joint [m, m, rad]
#: (Franka's documentation, as Gaz et al. Table I).
PANDA_DH = ((0.0, 0.333, 0.0), (0.0, 0.0, -np.pi / 2), (0.0, 0.316, np.pi / 2),
            (0.0825, 0.0, np.pi / 2), (-0.0825, 0.384, -np.pi / 2), (0.0, 0.0, np.pi / 2),
            (0.088, 0.0, np.pi / 2))
#: c1z does not enter the dynamics ("*" in Table VIII); any value will do.
PANDA_C1Z = -0.1


def gaz_feasible(data: Path = DATA) -> dict[str, float]:
    """p̂ of Tables VIII–IX of Gaz et al.'s supplementary material: ``m1`` [kg], ``c1x`` [m]
    (centre of mass in the DH frame), ``I1xx`` [kg·m²] (about the centre of mass) … (70)."""
    key = re.compile(r"^(m[1-7]|c[1-7][xyz]|I[1-7](xx|xy|xz|yy|yz|zz))$")
    values: dict[str, float] = {}
    text = (data / "supplementary.txt").read_text(encoding="utf-8")
    for line in text[text.index("TABLE VIII"):].splitlines():
        parts = line.split()
        if len(parts) >= 5 and key.match(parts[0]) and parts[0] not in values:
            values[parts[0]] = PANDA_C1Z if parts[3] == "*" else float(parts[3])
    if len(values) != N_JOINTS * 10:
        raise SystemExit(f"expected 70 feasible parameters in {data / 'supplementary.txt'}, "
                         f"found {len(values)}")
    return values


def panda_urdf(data: Path = DATA) -> str:
    """The Panda's URDF: modified-DH joint frames (each joint about its frame's z), links
    ``panda_link0`` (the fixed base) to ``panda_link7`` with Gaz et al.'s p̂ as inertials."""
    p = gaz_feasible(data)
    out = ['<?xml version="1.0"?>', '<robot name="panda_gaz2019">',
           '  <link name="panda_link0"/>']
    for i, (a, d, alpha) in enumerate(PANDA_DH, start=1):
        # Frame i = Rx(α) Tx(a) Rz(θ) Tz(d) of frame i-1: origin (a, −sin α·d, cos α·d),
        # rpy (α, 0, 0).
        xyz = (float(a), float(-np.sin(alpha) * d), float(np.cos(alpha) * d))
        out.append(f'  <joint name="panda_joint{i}" type="revolute">'
                   f'<parent link="panda_link{i - 1}"/><child link="panda_link{i}"/>'
                   f'<origin xyz="{xyz[0]!r} {xyz[1]!r} {xyz[2]!r}" rpy="{float(alpha)!r} 0 0"/>'
                   '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="87" velocity="3"/>'
                   '</joint>')
        out.append(
            f'  <link name="panda_link{i}"><inertial>'
            f'<origin xyz="{p[f"c{i}x"]} {p[f"c{i}y"]} {p[f"c{i}z"]}" rpy="0 0 0"/>'
            f'<mass value="{p[f"m{i}"]}"/>'
            f'<inertia ixx="{p[f"I{i}xx"]}" ixy="{p[f"I{i}xy"]}" ixz="{p[f"I{i}xz"]}" '
            f'iyy="{p[f"I{i}yy"]}" iyz="{p[f"I{i}yz"]}" izz="{p[f"I{i}zz"]}"/>'
            '</inertial></link>')
    out.append("</robot>")
    return "\n".join(out) + "\n"


def read_run(data: Path = DATA) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """t (N,) [s], q, q̇, τ (N, 7) of the excitation run."""

    def column(name: str) -> FloatArray:
        values = np.loadtxt(data / f"exciting_traj_{name}.txt")
        return np.asarray(values.reshape(-1, N_JOINTS), dtype=np.float64)

    t_s = np.asarray(np.loadtxt(data / "exciting_traj_time.txt"), dtype=np.float64)
    q, dq, tau = column("positions"), column("velocity"), column("torques")
    if not t_s.shape[0] == q.shape[0] == dq.shape[0] == tau.shape[0]:
        raise SystemExit(f"{data}: time, positions, velocities and torques differ in length "
                         f"({t_s.shape[0]}, {q.shape[0]}, {dq.shape[0]}, {tau.shape[0]})")
    return t_s, q, dq, tau


def write_log(out: Path, *, data: Path = DATA, start: float = 0.0, stop: float = 1.0,
              force: bool = False) -> int:
    """Write samples [``start``·N, ``stop``·N) of the run to ``out``; the number written."""
    from legid.recording import JointSamples
    from legid.schema import META_ROBOT, META_VELOCITY_CONVENTION, VELOCITY_INSTANTANEOUS
    from recorder.mcap_writer import write_mcap

    t_s, q, dq, tau = read_run(data)
    n = t_s.shape[0]
    rows = slice(round(start * n), round(stop * n))
    joints = JointSamples(
        t_ns=np.round(t_s[rows] * 1e9).astype(np.int64), names=JOINT_NAMES,
        position=q[rows], velocity=dq[rows], effort=tau[rows],
    )
    metadata = {META_ROBOT: "panda_gaz2019", META_VELOCITY_CONVENTION: VELOCITY_INSTANTANEOUS}
    write_mcap(out, joints=joints, imu=None, urdf=panda_urdf(data), metadata=metadata,
               force=force)
    return int(joints.t_ns.shape[0])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python examples/panda_gaz2019.py",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=DATA, help=f"the data folder ({DATA})")
    parser.add_argument("--out", type=Path, required=True, help="the .mcap file to write")
    parser.add_argument("--from", dest="start", type=float, default=0.0,
                        help="first sample, as a fraction of the run (default 0)")
    parser.add_argument("--to", dest="stop", type=float, default=1.0,
                        help="end, as a fraction of the run (default 1)")
    parser.add_argument("--force", action="store_true", help="replace an existing file")
    args = parser.parse_args(argv)
    if not 0.0 <= args.start < args.stop <= 1.0:
        parser.error(f"expected 0 <= --from < --to <= 1, got {args.start} and {args.stop}")
    if not (args.data / "exciting_traj_time.txt").is_file():
        parser.error(f"{args.data} has no exciting_traj_time.txt; give the folder of "
                     "FrankaEmikaPandaDynModel's data with --data")
    from legid.errors import RecordingError

    try:
        n = write_log(args.out, data=args.data, start=args.start, stop=args.stop,
                      force=args.force)
    except RecordingError as err:
        parser.error(str(err).replace("pass force=True (--force)", "use --force"))
    print(f"wrote {args.out} ({n} samples, {N_JOINTS} joints, no IMU)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
