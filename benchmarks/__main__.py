"""Run every benchmark and write ``docs/benchmarks.md``.

``python -m benchmarks --all`` (``make bench``) or ``--quick`` (``make bench-quick``). Each
``benchmarks/bench_*.py`` is run in its own process (so peak-memory figures are its own) and
prints a Markdown section on stdout; this runner adds the machine and the versions.
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib.metadata as md
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("numpy", "scipy", "pin", "pybullet", "mcap", "rosbags", "rerun-sdk", "filterpy",
            "cvxpy", "clarabel")


def _machine() -> str:
    mem_gib = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    versions = []
    for name in PACKAGES:
        try:
            versions.append(f"{name} {md.version(name)}")
        except md.PackageNotFoundError:
            versions.append(f"{name} (absent)")
    return (
        f"- machine: {platform.machine()}, {os.cpu_count()} cores, {mem_gib:.0f} GiB, "
        f"{platform.system()} {platform.release()}\n"
        f"- Python {platform.python_version()}; {', '.join(versions)}\n"
    )


def _nested(section: str) -> str:
    """A benchmark's Markdown one heading level down, under the page's own title."""
    lines = section.splitlines()
    in_code = False
    for i, line in enumerate(lines):
        if line.startswith("```"):
            in_code = not in_code
        elif not in_code and line.startswith("#"):
            lines[i] = "#" + line
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--all", action="store_true", help="full benchmarks (default)")
    mode.add_argument("--quick", action="store_true", help="reduced sizes, a few minutes")
    parser.add_argument("--only", action="append", default=[], help="run only bench_<NAME>")
    parser.add_argument("--out", default=str(ROOT / "docs" / "benchmarks.md"))
    args = parser.parse_args(argv)
    scripts = sorted((ROOT / "benchmarks").glob("bench_*.py"))
    if args.only:
        scripts = [s for s in scripts if s.stem.removeprefix("bench_") in args.only]
    sections = []
    failed = []
    for script in scripts:
        cmd = [sys.executable, "-m", f"benchmarks.{script.stem}"]
        cmd += ["--quick"] if args.quick else []
        print(f"running {' '.join(cmd[1:])} ...", file=sys.stderr, flush=True)
        start = time.perf_counter()
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - start
        if proc.returncode != 0:
            failed.append(script.stem)
            sections.append(f"## {script.stem}\n\nFAILED (exit {proc.returncode}):\n\n```\n"
                            f"{proc.stderr[-3000:]}\n```\n")
            continue
        sections.append(_nested(proc.stdout.strip()) + f"\n\n_(`python -m benchmarks.{script.stem}"
                        f"{' --quick' if args.quick else ''}`, {wall:.0f} s)_\n")
    mode_name = "quick" if args.quick else "full"
    text = (
        "# Benchmarks\n\n"
        f"Written by `python -m benchmarks {'--quick' if args.quick else '--all'}` "
        f"({mode_name} run, {dt.date.today().isoformat()}). Ratios are measured side by side in "
        "one run; absolute times vary on shared machines.\n\n"
        + _machine() + "\n" + "\n".join(sections)
    )
    Path(args.out).write_text(text)
    print(f"wrote {args.out}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
