"""Other makers' quadrupeds analyzed with defaults (issue 14 item 8).

For every quadruped whose URDF is in ``../shared/external/unitree-urdfs`` or in
``pybullet_data`` (skipped when the file is absent; a robot the recorder cannot load or hang is
listed with the reason), and every seed: a realistic hang log (``legid-record --scenario hang
--profile realistic --urdf URDF --duration D --seed S``), then ``legid-analyze LOG --json OUT
--no-rrd`` with nothing else (the defaults a user gets), read back from the JSON. Per limb:
the number of base parameters, direct's 3σ coverage (share of base parameters with
|estimate − truth| ≤ 3 standard errors; the truth is the recorder's, in the log), and the
held-out torque error in % of each joint's torque RMS, worst joint, on the moving samples
(``holdout_relative``) and on every held-out sample (``holdout_relative_all``).

Targets (issue 14): coverage ≥ 95 % and held-out error on the moving samples ≤ 3 %.

    python -m benchmarks.bench_robots [--robots go1,a1] [--seeds 1,2] [--duration 20]
                                      [--docs docs/benchmarks.md]

``--quick`` (``make bench-quick``): the first two robots found, one seed, 8 s. ``--docs``
writes the table into that Markdown file, between ``<!-- bench_robots -->`` markers (added at
the end the first time).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import re
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet_data

from legid.cli import run
from recorder.scenarios import ScenarioConfig, record

ROOT = Path(__file__).resolve().parents[1]
_PB = Path(pybullet_data.getDataPath())
_UNITREE = ROOT / ".." / "shared" / "external" / "unitree-urdfs"

#: Every quadruped URDF of the two collections (name -> file).
ROBOTS: dict[str, Path] = {
    "a2": _UNITREE / "a2.urdf",
    "aliengo": _UNITREE / "aliengo.urdf",
    "as2": _UNITREE / "as2.urdf",
    "b2": _UNITREE / "b2_description.urdf",
    "b2w": _UNITREE / "b2w_description.urdf",
    "go1": _UNITREE / "go1.urdf",
    "go2": _UNITREE / "go2_description.urdf",
    "go2w": _UNITREE / "go2w_description.urdf",
    "a1 (pybullet_data)": _PB / "a1/a1.urdf",
    "aliengo (pybullet_data)": _PB / "aliengo/aliengo.urdf",
    "laikago (pybullet_data)": _PB / "laikago/laikago_toes_zup.urdf",
    "mini_cheetah (pybullet_data)": _PB / "mini_cheetah/mini_cheetah.urdf",
    "minitaur (pybullet_data)": _PB / "quadruped/minitaur.urdf",
    "quadruped (pybullet_data)": _PB / "quadruped/quadruped.urdf",
    "spirit40 (pybullet_data)": _PB / "quadruped/spirit40.urdf",
    "vision60 (pybullet_data)": _PB / "quadruped/vision60.urdf",
}
COVERAGE_TARGET = 0.95
HOLDOUT_TARGET = 0.03
SIGMAS = 3.0
#: A held-out miss is marked as the noise floor's when the worst joint's filtered torque-sensor
#: noise (``limbs.<limb>.torque_noise_floor``) is at least this share of its error.
FLOOR_SHARE = 0.7
MARK = "<!-- bench_robots -->"


@dataclass
class LimbRow:
    """One limb of one log."""

    limb: str
    n_base: int
    covered: int  # direct's base parameters within 3σ of the truth
    compared: int  # base parameters with a truth and a finite estimate and σ
    holdout_moving: float  # worst joint, fraction of its torque RMS
    holdout_all: float
    floor: float = math.nan  # that joint's filtered torque-sensor noise, fraction of its RMS


@dataclass
class RobotRun:
    """One robot and seed: its limbs, or why there are none."""

    robot: str
    seed: int
    limbs: list[LimbRow] = field(default_factory=list)
    failure: str = ""
    record_s: float = 0.0
    analyze_s: float = 0.0


def _one_line(err: BaseException | str) -> str:
    text = str(err).strip().splitlines()
    return re.sub(r"\s+", " ", text[-1] if text else type(err).__name__)[:160]


def _limb_rows(document: dict[str, object]) -> list[LimbRow]:
    rows = []
    limbs = document["limbs"]
    assert isinstance(limbs, dict)
    for name, limb in limbs.items():
        direct = limb["methods"].get("direct")
        if direct is None:
            continue
        truth = np.array([np.nan if p["true"] is None else p["true"]
                          for p in limb["base_parameters"]], dtype=np.float64)
        est = np.array([np.nan if v is None else v for v in direct["estimates"]], np.float64)
        se = np.array([np.nan if v is None else v for v in direct["std_errors"]], np.float64)
        ok = np.isfinite(truth) & np.isfinite(est) & np.isfinite(se)
        covered = int(np.sum(np.abs(est[ok] - truth[ok]) <= SIGMAS * se[ok]))

        def worst(key: str, entry: dict[str, list[float | None]] = direct) -> float:
            values = [v for v in (entry.get(key) or []) if v is not None]
            return float(max(values)) if values else math.nan

        moving = [math.nan if v is None else v for v in direct.get("holdout_relative") or []]
        noise = [math.nan if n is None or r is None or r <= 0 else n / r for n, r in
                 zip(limb.get("torque_noise_floor") or [], limb["torque_rms_holdout"] or [],
                     strict=False)]
        floor = (noise[int(np.nanargmax(moving))] if moving and noise
                 and np.isfinite(moving).any() else math.nan)
        rows.append(LimbRow(name, len(limb["base_parameters"]), covered, int(ok.sum()),
                            worst("holdout_relative"), worst("holdout_relative_all"), floor))
    return rows


def run_robot(robot: str, urdf: Path, seed: int, duration_s: float, folder: Path) -> RobotRun:
    """Record and analyze one robot's realistic hang."""
    out = RobotRun(robot, seed)
    log = folder / f"{re.sub(r'[^a-z0-9]+', '_', robot)}_{seed}.mcap"
    start = time.perf_counter()
    try:
        record(ScenarioConfig(scenario="hang", profile="realistic", seed=seed,
                              duration_s=duration_s, urdf=urdf), log)
    except Exception as err:  # a robot the recorder cannot load or hang: listed, not fatal
        out.failure = f"not recorded: {_one_line(err)}"
        return out
    out.record_s = time.perf_counter() - start
    doc = log.with_suffix(".json")
    start = time.perf_counter()
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        code = run([str(log), "--json", str(doc), "--no-rrd", "--quiet"])
    out.analyze_s = time.perf_counter() - start
    if code != 0:
        out.failure = f"legid-analyze exit {code}: {_one_line(stderr.getvalue() or '?')}"
        return out
    out.limbs = _limb_rows(json.loads(doc.read_text()))
    return out


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:.2f} %"


def table(runs: list[RobotRun], duration_s: float, seeds: list[int]) -> str:
    """The Markdown section."""
    lines = [
        "## Robots: other makers' quadrupeds, realistic hang, defaults (issue 14 item 8)",
        "",
        f"`legid-record --scenario hang --profile realistic --urdf URDF --duration "
        f"{duration_s:g} --seed S` (seeds {', '.join(map(str, seeds))}), then "
        "`legid-analyze LOG --json OUT --no-rrd`. *coverage*: direct's base parameters with "
        f"|estimate − truth| ≤ {SIGMAS:g}σ (target ≥ {COVERAGE_TARGET:.0%}); *held-out*: worst "
        "joint's held-out torque RMS error in % of its torque RMS, on the moving samples "
        f"(target ≤ {HOLDOUT_TARGET:.0%}) and on every held-out sample; *noise floor*: that "
        "joint's filtered torque-sensor noise in % of its torque RMS, where it is at least "
        f"{FLOOR_SHARE:.0%} of the error (no parameters predict the held-out torque better).",
        "",
        "| robot | seed | limb | base parameters | direct coverage | held-out (moving) | "
        "held-out (all) | targets |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        if r.failure:
            lines.append(f"| {r.robot} | {r.seed} | – | – | – | – | – | {r.failure} |")
            continue
        for limb in r.limbs:
            cov = limb.covered / limb.compared if limb.compared else math.nan
            met = (cov >= COVERAGE_TARGET and limb.holdout_moving <= HOLDOUT_TARGET)
            verdict = "met" if met else "**missed**"
            at_floor = limb.floor >= FLOOR_SHARE * limb.holdout_moving
            if limb.holdout_moving > HOLDOUT_TARGET and at_floor:
                verdict += f" (noise floor {_pct(limb.floor)})"
            lines.append(
                f"| {r.robot} | {r.seed} | {limb.limb} | {limb.n_base} | "
                f"{limb.covered}/{limb.compared} ({_pct(cov)}) | {_pct(limb.holdout_moving)} | "
                f"{_pct(limb.holdout_all)} | {verdict} |")
    done = [r for r in runs if not r.failure]
    if done:
        covered = sum(limb.covered for r in done for limb in r.limbs)
        compared = sum(limb.compared for r in done for limb in r.limbs)
        worst = max((limb.holdout_moving for r in done for limb in r.limbs), default=math.nan)
        lines += ["", f"Over {len(done)} logs: direct covers {covered}/{compared} base "
                      f"parameters ({_pct(covered / compared if compared else math.nan)}); "
                      f"worst held-out error on the moving samples {_pct(worst)}. Record "
                      f"{sum(r.record_s for r in done):.0f} s, analyze "
                      f"{sum(r.analyze_s for r in done):.0f} s in all."]
    return "\n".join(lines) + "\n"


def write_docs(path: Path, section: str) -> None:
    """Replace this benchmark's section of ``path`` (between two :data:`MARK` lines), or
    append it."""
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    block = f"{MARK}\n{section}{MARK}\n"
    parts = text.split(MARK + "\n")
    if len(parts) >= 3:
        text = parts[0] + block + (MARK + "\n").join(parts[2:])
    else:
        text = text.rstrip("\n") + "\n\n" + block
    path.write_text(text, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_robots")
    parser.add_argument("--robots", default="",
                        help=f"comma-separated names (default: all): {', '.join(ROBOTS)}")
    parser.add_argument("--seeds", default="1", help="comma-separated seeds (default 1)")
    parser.add_argument("--duration", type=float, default=20.0, help="log length [s]")
    parser.add_argument("--quick", action="store_true",
                        help="the first two robots found, one seed, 8 s")
    parser.add_argument("--docs", type=Path, default=None,
                        help="write the table into this Markdown file (docs/benchmarks.md)")
    args = parser.parse_args(argv)
    names = [n.strip() for n in args.robots.split(",") if n.strip()] or list(ROBOTS)
    unknown = [n for n in names if n not in ROBOTS]
    if unknown:
        parser.error(f"unknown robot(s) {', '.join(unknown)}: choose from {', '.join(ROBOTS)}")
    present = [n for n in names if ROBOTS[n].is_file()]
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    duration = args.duration
    if args.quick:
        present, seeds, duration = present[:2], seeds[:1], 8.0
    absent = [n for n in names if n not in present and not args.quick]
    runs = []
    with tempfile.TemporaryDirectory(prefix="legid-bench-robots-") as folder:
        for name in present:
            for seed in seeds:
                runs.append(run_robot(name, ROBOTS[name], seed, duration, Path(folder)))
    section = table(runs, duration, seeds)
    if absent:
        section += f"\nSkipped (URDF absent): {', '.join(absent)}.\n"
    print(section)
    if args.docs is not None:
        write_docs(args.docs, section.replace("## Robots", "### Robots", 1))  # nested
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
