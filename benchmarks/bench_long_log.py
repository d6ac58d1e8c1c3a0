"""What repeats in every batch of a long log: one noise source at a time (issue 14 item 9).

Realistic paper16 hangs (seed 1) with sensor profiles that differ from ``realistic`` in one
source, each analyzed with the 60-minute log's filter forced (Savitzky–Golay, 77 ms, order 7),
``accel_bias="off"``, limbs LF and RF, ``direct`` and ``direct_accfree``. Printed per profile:
the absolute error and z = error / σ of the parameters the hour put furthest out (LF_HAA.fc,
LF_HAA.fv; RF_HAA.fc; direct_accfree's LF b17 and RF b20), and each method's median |z| and 3σ
coverage over both limbs. The profiles (``docs/results.md`` §2, "A long log"):

- ``realistic-0``: ``realistic`` without the drives' torque noise (the recorder before it),
- ``quantized``: exact sensors but the 19-bit encoder's positions (the simulator's velocity),
- ``quantized+offset``: the same with the encoder's zero moved by half a step and more per joint
  (another realization of the same quantization),
- ``realistic``: today's profile (drive noise 0.05 N·m).

    python -m benchmarks.bench_long_log [--duration 600] [--profiles a,b] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from legid import AnalysisOptions, analyze
from legid.options import MethodName
from legid.signals import SavgolSettings
from recorder import sensors
from recorder.scenarios import ScenarioConfig, record

LIMBS = ("LF", "RF")
METHODS: tuple[MethodName, ...] = ("direct", "direct_accfree")
FILTER = SavgolSettings(window_s=0.077, polyorder=7)  # the hour's joint filter
STEP = 2.0 * np.pi / 2**19  # [rad] the realistic encoder's step
# (limb, method, base parameter index, label) shown one by one
SHOWN: tuple[tuple[str, MethodName, int, str], ...] = (
    ("LF", "direct", 4, "LF_HAA.fc"), ("LF", "direct", 3, "LF_HAA.fv"),
    ("RF", "direct", 4, "RF_HAA.fc"), ("LF", "direct_accfree", 16, "LF b17"),
    ("RF", "direct_accfree", 19, "RF b20"))
PROFILES = ("realistic-0", "quantized", "quantized+offset", "realistic")


def _profile(name: str) -> sensors.SensorProfile:
    real, ideal = sensors.PROFILES["realistic"], sensors.PROFILES["ideal"]
    if name == "realistic-0":
        return dataclasses.replace(real, name=name, actuator_noise=0.0)
    if name.startswith("quantized"):
        return dataclasses.replace(ideal, name=name, encoder_bits=real.encoder_bits)
    return real


@contextmanager
def _registered(prof: sensors.SensorProfile, offset: bool) -> Iterator[str]:
    """``prof`` under a temporary name; ``offset``: the encoder's zero moved per joint."""
    name = f"bench-{prof.name}"
    sensors.PROFILES[name] = dataclasses.replace(prof, name=name)
    original = sensors.SensorStream.joints

    def shifted(self: sensors.SensorStream, position: np.ndarray, velocity: np.ndarray,
                torque: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = 0.5 * STEP * (1.0 + 0.37 * np.arange(position.shape[1]))
        q, dq, tau = original(self, position + c, velocity, torque)
        return q - c, dq, tau

    if offset:
        sensors.SensorStream.joints = shifted  # type: ignore[method-assign]
    try:
        yield name
    finally:
        sensors.SensorStream.joints = original  # type: ignore[method-assign]
        del sensors.PROFILES[name]


def row(profile: str, duration_s: float, folder: Path) -> str:
    """One Markdown row: record, analyze, figures."""
    log = folder / f"{profile.replace('+', '_')}.mcap"
    with _registered(_profile(profile), profile.endswith("offset")) as name:
        record(ScenarioConfig(scenario="hang", profile=name, seed=1, duration_s=duration_s), log)
    result = analyze(log, AnalysisOptions(limbs=LIMBS, methods=METHODS, filter_settings=FILTER,
                                          accel_bias="off"))
    errors: dict[tuple[str, MethodName], tuple[np.ndarray, np.ndarray]] = {}
    for limb in LIMBS:
        analysis = result.limbs[limb]
        truth = analysis.true_values
        assert truth is not None  # the recorder's log carries its truth
        for method in METHODS:
            r = analysis.methods[method].result
            errors[limb, method] = (r.estimates - truth, r.std_errors)
    cells = []
    for limb, method, i, _ in SHOWN:
        e, s = errors[limb, method]
        cells.append(f"{e[i]:+.4f} ({e[i] / s[i]:+.1f})")
    for method in METHODS:
        z = np.concatenate([errors[limb, method][0] / errors[limb, method][1] for limb in LIMBS])
        cells.append(f"{np.median(np.abs(z)):.2f} / {100 * np.mean(np.abs(z) <= 3):.1f} %")
    log.unlink()
    return f"| {profile} | " + " | ".join(cells) + " |"


def main(argv: list[str] | None = None) -> int:
    """Print the Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="[s] (default: 600)")
    parser.add_argument("--profiles", default=",".join(PROFILES))
    parser.add_argument("--quick", action="store_true", help="120 s logs")
    args = parser.parse_args(argv)
    duration = 120.0 if args.quick else args.duration
    print("### What repeats in every batch of a long log (`benchmarks/bench_long_log.py`)\n")
    print(f"paper16 realistic-type hangs of {duration:g} s, seed 1; SG 77 ms order 7 forced, "
          "`accel_bias='off'`; error (z) of single base parameters, and median |z| / 3σ "
          "coverage over LF and RF.\n")
    labels = [label for *_, label in SHOWN]
    print("| profile | " + " | ".join(labels) + " | direct | direct_accfree |")
    print("|---" * (len(labels) + 3) + "|")
    with tempfile.TemporaryDirectory() as tmp:
        for profile in args.profiles.split(","):
            print(row(profile, duration, Path(tmp)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
