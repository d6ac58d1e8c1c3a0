"""Contact forces on one trot from hang identifications of several seeds, with the truth's floor.

For one robot of ``benchmarks.recorder_robots.ROBOTS``: one 20 s realistic trot (seed 1), and
for each hang seed a 20 s realistic hang, ``legid-analyze hang.mcap --json hang.json`` and
``legid-analyze trot.mcap --params hang.json``; each foot's vertical RMS error as a share of
m·g / 4 (the issue 15 target: ≤ 5 %). The floor row uses the hang log's *true* base parameters
(its JSON's ``true`` field) in place of eb's estimates: what the contact estimation itself
leaves. Run the analyzer of another checkout by setting ``PYTHONPATH`` to it (the logs are
written by the recorder of the checkout that runs this script unless ``--logs`` names a folder
holding them from an earlier run).

    python -m benchmarks.bench_hang_forces [--quick] [--robot solo12] [--seeds 1 2 3] [--logs DIR]

``--quick``: hang seed 1 only (``python -m benchmarks --quick`` runs it so).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.recorder_robots import ROBOTS, _mass, robot_urdf
from recorder.scenarios import ScenarioConfig, record
from recorder.sim import GRAVITY


def _analyze(*args: str) -> None:
    done = subprocess.run([sys.executable, "-m", "legid.cli", *args, "--no-rrd", "--quiet",
                           "--force"], capture_output=True, text=True, check=False)
    if done.returncode != 0 and "--params" in args:
        raise SystemExit(done.stderr.strip().splitlines()[-1])


def _shares(trot_json: Path, weight: float) -> dict[str, float]:
    forces = json.loads(trot_json.read_text(encoding="utf-8"))["contact_forces"]
    return {foot: 100 * f["rms_error_vertical"] / (weight / 4) for foot, f in forces.items()
            if f.get("rms_error_vertical") is not None}


def _with_truth(hang_json: Path, out: Path) -> None:
    """``hang_json`` with eb's estimates replaced by each limb's true base parameters."""
    document = json.loads(hang_json.read_text(encoding="utf-8"))
    for limb in document["limbs"].values():
        limb["methods"]["eb"]["estimates"] = [p["true"] for p in limb["base_parameters"]]
    out.write_text(json.dumps(document), encoding="utf-8")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="solo12")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--logs", type=Path, help="folder for (or with) trot.mcap, hang<seed>.mcap")
    parser.add_argument("--quick", action="store_true", help="hang seed 1 only")
    args = parser.parse_args()
    seeds = [1] if args.quick else args.seeds
    weight = _mass(ROBOTS[args.robot]) * GRAVITY
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        urdf = robot_urdf(args.robot, tmp)
        logs = args.logs or tmp
        logs.mkdir(parents=True, exist_ok=True)
        trot = logs / "trot.mcap"
        if not trot.is_file():
            record(ScenarioConfig(scenario="trot", profile="realistic", duration_s=20.0,
                                  urdf=urdf), trot, force=True)
        print(f"## Contact forces from hang seeds (`benchmarks/bench_hang_forces.py`)\n\n"
              f"{args.robot}: worst foot's vertical RMS error on one 20 s realistic trot "
              "(seed 1), as a share of m·g / 4, from each 20 s realistic hang's eb parameters; "
              "the floor: the true base parameters.\n")
        print(f"| {args.robot} hang seed | " + " | ".join(("FL", "FR", "HL", "HR"))
              + " | worst | truth's floor, worst |")
        print("|---|---:|---:|---:|---:|---:|---:|")
        for seed in seeds:
            hang = logs / f"hang{seed}.mcap"
            if not hang.is_file():
                record(ScenarioConfig(scenario="hang", profile="realistic", duration_s=20.0,
                                      urdf=urdf, seed=seed), hang, force=True)
            hang_json, truth_json = tmp / "hang.json", tmp / "truth.json"
            _analyze(str(hang), "--json", str(hang_json))
            _analyze(str(trot), "--params", str(hang_json), "--json", str(tmp / "trot.json"))
            shares = _shares(tmp / "trot.json", weight)
            _with_truth(hang_json, truth_json)
            _analyze(str(trot), "--params", str(truth_json), "--json", str(tmp / "floor.json"))
            floor = max(_shares(tmp / "floor.json", weight).values())
            cells = " | ".join(f"{v:.2f} %" for v in shares.values())
            print(f"| {seed} | {cells} | {max(shares.values()):.2f} % | {floor:.2f} % |",
                  flush=True)


if __name__ == "__main__":
    main()
