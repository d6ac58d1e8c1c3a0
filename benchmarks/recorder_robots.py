"""Recorder rows per robot: ``hang``, ``shake`` and ``trot`` on every quadruped the recorder
knows, and contact forces estimated on the trot from a realistic hang identification.

For each robot (skipped when its URDF is not installed): real-time factor of each scenario
(simulated seconds per CPU second of this process, ``record`` including the MCAP file),
whether the trot fell (and when), the contact-sum error of the trot (mean of Σ_feet F_z over
the log against m·g, m from pinocchio; a trot's mean vertical ground force is the weight up to
m·Δv_z / T), and the issue's target: ``legid-analyze hang.mcap --json hang.json`` then
``legid-analyze trot.mcap --params hang.json --json trot.json``, each foot's vertical RMS error
against 5 % of the weight share m·g / 4.

    python -m benchmarks.bench_recorder --robots [--quick] [--robot NAME ...]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet_data

from legid import io
from legid.errors import LegidError
from legid.model import RobotModel
from recorder.scenarios import ScenarioConfig, record
from recorder.sim import GRAVITY

_ERD = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
_PB = Path(pybullet_data.getDataPath())
_UNITREE = Path(__file__).resolve().parents[1] / ".." / "shared" / "external" / "unitree-urdfs"

ROBOTS: dict[str, Path | None] = {
    "paper16": None,
    "a1 (pybullet_data)": _PB / "a1/a1.urdf",
    "aliengo (pybullet_data)": _PB / "aliengo/aliengo.urdf",
    "laikago (pybullet_data)": _PB / "laikago/laikago_toes_zup.urdf",
    "mini_cheetah (pybullet_data)": _PB / "mini_cheetah/mini_cheetah.urdf",
    "spirit40 (pybullet_data)": _PB / "quadruped/spirit40.urdf",
    "vision60 (pybullet_data)": _PB / "quadruped/vision60.urdf",
    "go1": _UNITREE / "go1.urdf",
    "go2": _UNITREE / "go2_description.urdf",
    "aliengo": _UNITREE / "aliengo.urdf",
    "a2": _UNITREE / "a2.urdf",
    "b2": _UNITREE / "b2_description.urdf",
    "as2": _UNITREE / "as2.urdf",
    "go2w": _UNITREE / "go2w_description.urdf",
    "b2w": _UNITREE / "b2w_description.urdf",
    "anymal": _ERD / "anymal_b_simple_description/robots/anymal.urdf",
    "anymal_c": _ERD / "anymal_c_simple_description/urdf/anymal.urdf",
    "hyq": _ERD / "hyq_description/robots/hyq_no_sensors.urdf",
    "solo12": _ERD / "solo_description/robots/solo12.urdf",
}

#: Robots whose collision meshes are hidden: the URDF alone in a temporary folder (no package
#: around it; run with ``ROS_PACKAGE_PATH`` unset), so that every mesh gets its stand-in
#: (``recorder.mesh_standin``). B2-W and Go2-W of the shared folder have no meshes anyway.
MESHES_HIDDEN: dict[str, Path] = {
    "solo12-nomesh": _ERD / "solo_description/robots/solo12.urdf",
    "go2-erd-nomesh": _ERD / "go2_description/urdf/go2.urdf",
    "hyq-nomesh": _ERD / "hyq_description/robots/hyq_no_sensors.urdf",
}
ROBOTS.update(MESHES_HIDDEN)


def robot_urdf(name: str, tmp: Path) -> Path | None:
    """The URDF to record ``name`` from: a lone copy in ``tmp`` for :data:`MESHES_HIDDEN`."""
    urdf = ROBOTS[name]
    if name not in MESHES_HIDDEN or urdf is None:
        return urdf
    copy = tmp / "hidden" / urdf.name
    copy.parent.mkdir(exist_ok=True)
    copy.write_bytes(urdf.read_bytes())
    return copy


@dataclass
class RobotRow:
    """One robot's figures (None: not measured)."""

    name: str
    hang_rtf: float | None = None
    shake_rtf: float | None = None
    trot_rtf: float | None = None
    trot_outcome: str = ""
    contact_sum_error: float | None = None  # share of m·g
    force_error_share: float | None = None  # worst foot's vertical RMS / (m·g / 4)
    note: str = ""


def _mass(urdf: Path | None) -> float:
    text = (urdf.read_text(encoding="utf-8") if urdf is not None
            else (Path(__file__).resolve().parents[1] / "recorder/robots/paper16.urdf")
            .read_text(encoding="utf-8"))
    return float(sum(i.mass for i in RobotModel.from_urdf(text).free_flyer_model().inertias))


def _timed(config: ScenarioConfig, out: Path) -> tuple[float, object]:
    """Real-time factor on CPU time (simulated / CPU seconds of this process) and the result."""
    start = time.process_time()
    result = record(config, out, force=True)
    return config.duration_s / (time.process_time() - start), result


def _analyze(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "legid.cli", *args, "--no-rrd", "--quiet"],
                          capture_output=True, text=True, check=False)


def measure(
    name: str, urdf: Path | None, *, short_s: float, trot_s: float, tmp: Path,
    trot_only: bool = False,
) -> RobotRow:
    """Every figure of one robot (``trot_only``: the trot and its contact sum)."""
    row = RobotRow(name)
    weight = _mass(urdf) * GRAVITY
    hang, shake, trot = tmp / "hang.mcap", tmp / "shake.mcap", tmp / "trot.mcap"
    if not trot_only:
        try:
            row.hang_rtf, _ = _timed(ScenarioConfig(scenario="hang", profile="realistic",
                                                    duration_s=trot_s, urdf=urdf), hang)
            row.shake_rtf, _ = _timed(ScenarioConfig(scenario="shake", duration_s=short_s,
                                                     urdf=urdf), shake)
        except LegidError as err:
            row.note = f"hang/shake: {str(err)[:90]}"
            return row
    try:
        row.trot_rtf, result = _timed(ScenarioConfig(scenario="trot", profile="realistic",
                                                     duration_s=trot_s, urdf=urdf), trot)
    except LegidError as err:
        row.trot_outcome = str(err)[:110]
        return row
    row.trot_outcome = "completed"
    del result  # record() returns a summary; the contact truth is read back from the log
    contacts = io.read_recording(trot).contacts
    total = sum(w.force[:, 2] for w in contacts.values())
    row.contact_sum_error = float(np.mean(total) / weight - 1.0)
    if trot_only:
        return row
    hang_json, trot_json = tmp / "hang.json", tmp / "trot.json"
    first = _analyze(str(hang), "--json", str(hang_json), "--force")
    second = _analyze(str(trot), "--params", str(hang_json), "--json", str(trot_json), "--force")
    if first.returncode != 0 or second.returncode != 0:
        row.note = (first.stderr or second.stderr).strip().splitlines()[-1][:110]
        return row
    forces = json.loads(trot_json.read_text(encoding="utf-8")).get("contact_forces", {})
    errors = [f["rms_error_vertical"] for f in forces.values()
              if f.get("rms_error_vertical") is not None]
    if errors:
        row.force_error_share = max(errors) / (weight / 4.0)
    return row


def _cell(value: float | None, fmt: str) -> str:
    return "–" if value is None else format(value, fmt)


def _factor(value: float | None) -> str:
    return "–" if value is None else f"{value:.2f}x"


def table(rows: list[RobotRow], short_s: float, trot_s: float) -> str:
    """The Markdown section."""
    lines = [
        "### Recorder per robot (`python -m benchmarks.bench_recorder --robots`)\n",
        f"hang {trot_s:g} s (realistic), shake {short_s:g} s (ideal), trot {trot_s:g} s "
        "(realistic), 1 kHz, `record` (simulation + MCAP); real-time factor = simulated time / "
        "CPU time of the process (on a loaded shared machine the wall clock is several times "
        f"longer; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the end). "
        "Contact sum: mean Σ F_z over the trot vs m·g. Force error: worst foot's vertical "
        "RMS from `legid-analyze trot.mcap --params hang.json`, as a share of m·g / 4 "
        "(target ≤ 5 %).\n",
        "| robot | hang | shake | trot | trot outcome | contact sum | force error | note |",
        "|---|---:|---:|---:|---|---:|---:|---|",
    ]
    for r in rows:
        contact = None if r.contact_sum_error is None else 100 * r.contact_sum_error
        force = None if r.force_error_share is None else 100 * r.force_error_share
        lines.append(
            f"| {r.name} | {_factor(r.hang_rtf)} | {_factor(r.shake_rtf)} | "
            f"{_factor(r.trot_rtf)} | {r.trot_outcome} | {_cell(contact, '+.3f')} % | "
            f"{_cell(force, '.2f')} % | {r.note} |"
        )
    return "\n".join(lines)


def run(names: list[str] | None, quick: bool, trot_only: bool = False) -> str:
    """Measure the robots ``names`` (all when None) and return the Markdown section."""
    short_s, trot_s = (2.0, 4.0) if quick else (4.0, 20.0)
    rows = []
    for name, urdf in ROBOTS.items():
        if names and name.split()[0] not in names and name not in names:
            continue
        if urdf is not None and not urdf.is_file():
            continue
        with tempfile.TemporaryDirectory() as tmp:
            row = measure(name, robot_urdf(name, Path(tmp)), short_s=short_s, trot_s=trot_s,
                          tmp=Path(tmp), trot_only=trot_only)
        print(row, file=sys.stderr, flush=True)
        rows.append(row)
    return table(rows, short_s, trot_s)


__all__ = ["MESHES_HIDDEN", "ROBOTS", "RobotRow", "measure", "robot_urdf", "run", "table"]
