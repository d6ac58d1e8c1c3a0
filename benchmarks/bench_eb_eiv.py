"""eb with and without its errors-in-variables correction, on the same noise draws.

The encoder sweep of ``bench_noise`` (17 and 21 bit; paper16 LF, realistic 20 s hang, both
filters), once as shipped (eb corrects each step with the encoders' error Grams) and once with
the correction turned off. Prints median / p90 relative error and the 3σ coverage of eb.

    python -m benchmarks.bench_eb_eiv [--seeds N]
"""

from __future__ import annotations

import argparse
from typing import Any

import legid.methods as registry
from benchmarks import bench_noise as noise
from recorder.scenarios import ScenarioConfig, simulate

BITS = (17, 21)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_eb_eiv")
    parser.add_argument("--seeds", type=int, default=4, help="seeds per level (default 4)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    args = parser.parse_args(argv)
    levels = [lvl for lvl in noise.noise_levels()
              if lvl.sweep == "encoder" and lvl.value in BITS]
    truth = simulate(ScenarioConfig(scenario="hang", profile="ideal",
                                    duration_s=noise.DURATION_S))
    corrected_solver = registry.solve_eb

    def plain_solver(*a: Any, **k: Any) -> Any:
        k["errors_in_variables"] = False
        return corrected_solver(*a, **k)

    print("| eb | bits | filter | median | p90 | coverage |\n|---|---|---|---|---|---|")
    for label, solver in (("corrected", corrected_solver), ("plain", plain_solver)):
        registry.solve_eb = solver  # type: ignore[assignment]  # forked workers inherit it
        table = noise.summarize(levels, noise.run_study(levels, args.seeds, args.jobs, truth))
        for (_, value, filt, method), row in table.items():
            if method == "eb":
                s = row["stats"]
                print(f"| {label} | {value:g} | {filt} | {100 * s.median:.2f}% | "
                      f"{100 * s.p90:.2f}% | {100 * s.coverage:.1f}% |", flush=True)
    registry.solve_eb = corrected_solver
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
