"""Foot contact-force accuracy on a trot, from parameters identified on a hang log (paper Fig. 5).

Records (in a temporary folder) a realistic ``hang`` log and a realistic ``trot`` log of paper16,
identifies the hang log (E-B), then estimates every foot's contact force on the trot log three
ways side by side — full IMU decoupling, without the rotation terms (§2 simplification), and
without the IMU (body assumed fixed and upright) — and prints a Markdown section with the RMS
errors against the simulator's contact forces (all samples, stance, swing) and the target
(5 % of a foot's weight share, 136.68 kg × 9.80665 m/s² / 4 ≈ 335 N → ≤ 17 N).

    .venv/bin/python benchmarks/bench_contact_forces.py [--quick]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from legid import AnalysisOptions, analyze
from legid.contact_forces import (
    DEFAULT_CUTOFF_HZ,
    FootForces,
    estimate_contact_forces,
    parameters_from_analysis,
)
from legid.schema import STANDARD_GRAVITY
from recorder.scenarios import ScenarioConfig, record

WEIGHT_SHARE_N = 136.68 * STANDARD_GRAVITY / 4  # [N] the simulator's gravity
TARGET_N = 0.05 * WEIGHT_SHARE_N
VARIANTS = {
    "IMU decoupling (ω, ω̇, f)": {},
    "no rotation (ω = ω̇ = 0)": {"rotation": False},
    "no IMU (body fixed)": {"use_imu": False},
}


def _row(label: str, forces: dict[str, FootForces]) -> str:
    cells = []
    for part in ("all", "stance", "swing"):
        vertical = [f.errors(part)["rms_error_vertical"] or np.nan for f in forces.values()]
        cells.append(f"{max(vertical):.1f}")
    three_d = max(f.errors("all")["rms_error_3d"] or np.nan for f in forces.values())
    return f"| {label} | {' | '.join(cells)} | {three_d:.1f} |"


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its Markdown section."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="8 s logs instead of 20 s")
    args = parser.parse_args(argv)
    duration = 8.0 if args.quick else 20.0
    with tempfile.TemporaryDirectory() as tmp:
        hang, trot = Path(tmp) / "hang.mcap", Path(tmp) / "trot.mcap"
        start = time.perf_counter()
        record(ScenarioConfig(scenario="hang", profile="realistic", duration_s=duration), hang)
        record(ScenarioConfig(scenario="trot", profile="realistic", duration_s=duration), trot)
        recorded = time.perf_counter() - start
        parameters = parameters_from_analysis(analyze(hang, AnalysisOptions(methods=("eb",))))
        rows = []
        per_foot: dict[str, FootForces] = {}
        for label, change in VARIANTS.items():
            options = AnalysisOptions(methods=("eb",), min_speed=0.0, holdout=0.0, **change)
            forces = estimate_contact_forces(analyze(trot, options), parameters)
            if not change:
                per_foot = forces
            rows.append(_row(label, forces))
    print(f"## Contact forces on a trot ({duration:g} s hang → {duration:g} s trot, realistic "
          f"sensors, E-B, {DEFAULT_CUTOFF_HZ:g} Hz low-pass)\n")
    print(f"Worst foot, RMS error [N]; target ≤ {TARGET_N:.1f} N vertical "
          f"(5 % of {WEIGHT_SHARE_N:.0f} N).\n")
    print("| decoupling | vertical, all | vertical, stance | vertical, swing | 3-D, all |")
    print("|---|---:|---:|---:|---:|")
    print("\n".join(rows))
    print("\nPer foot, IMU decoupling:\n")
    print("| foot | vertical [N] | 3-D [N] | true vertical RMS [N] | stance share |")
    print("|---|---:|---:|---:|---:|")
    for foot, f in per_foot.items():
        e = f.errors()
        print(f"| {foot} | {e['rms_error_vertical']:.1f} | {e['rms_error_3d']:.1f} | "
              f"{e['truth_rms']:.0f} | {f.summary()['stance_fraction']:.2f} |")
    print(f"\n(recording both logs took {recorded:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
