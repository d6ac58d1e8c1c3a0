"""Real data: the Franka Panda run of Gaz et al. 2019 with legid's defaults (issue 14 item 7).

The logs are written by ``examples/panda_gaz2019.py`` (one 7-joint limb on a fixed base, no
IMU): the whole run, its first three quarters (identification) and its last quarter
(validation). Measured in one run:

1. the whole run with the defaults: base parameters (inertial / friction), condition number,
   the sample selection the analysis chose, held-out torque error (last 25 %) on its moving
   samples and on every sample;
2. identification on the first three quarters (``holdout=0``), then ``--params`` validation on
   the identification data itself and on the last quarter (the measured torque, every sample and
   the samples identification would use), for the default friction model (fv+fc, and fo where
   the data show an offset: ``legid.friction_offset``) and the fixed models fv+fc and fv+fc+fo;
3. the twelve first-moment base coefficients, whose expressions are the same in Gaz et al.'s
   Table III and in legid's numerical base, against Gaz's π̂R−E and π̂CLS.

``--quick`` is the same (the data are one 20 s run). Skips when the data are absent.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path
from types import ModuleType

import numpy as np

from legid import AnalysisOptions
from legid.command import OutputRequest, analyze_log
from legid.friction import FrictionModel

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "external" / "panda-gaz2019"
#: Gaz et al. 2019, supplementary Table III, the first-moment rows: (legid's leading standard
#: parameter, Gaz's expression, π̂R−E, π̂CLS).
GAZ_FIRST_MOMENTS = (
    ("panda_link2.mc_x", "c2x m2", -0.0054, 0.0288),
    ("panda_link2.mc_y", "c2y m2 − 0.316 (m3 + … + m7) − c3z m3", -3.1026, -3.1363),
    ("panda_link3.mc_x", "c3x m3 + 0.0825 (m4 + … + m7)", 0.6874, 0.6803),
    ("panda_link3.mc_y", "c3y m3 − c4z m4", 0.0234, -0.0121),
    ("panda_link4.mc_x", "c4x m4 − 0.0825 (m5 + m6 + m7)", -0.4888, -0.4726),
    ("panda_link4.mc_y", "c4y m4 + c5z m5 + 0.384 (m5 + m6 + m7)", 1.7185, 1.7517),
    ("panda_link5.mc_x", "c5x m5", -0.0100, -0.0005),
    ("panda_link5.mc_y", "c5y m5 − c6z m6", 0.0771, 0.0817),
    ("panda_link6.mc_x", "c6x m6 + 0.088 m7", 0.1657, 0.1637),
    ("panda_link6.mc_y", "c6y m6 − c7z m7", -0.0677, -0.0623),
    ("panda_link7.mc_x", "c7x m7", 0.0062, 0.0013),
    ("panda_link7.mc_y", "c7y m7", -0.0005, 0.0048),
)
METHOD = "direct"


def panda_example() -> ModuleType:
    """``examples/panda_gaz2019.py`` as a module (the examples folder is not a package)."""
    spec = importlib.util.spec_from_file_location("panda_gaz2019",
                                                  ROOT / "examples" / "panda_gaz2019.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _pct(x: float) -> str:
    return f"{100 * x:.2f} %"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_real_data")
    parser.add_argument("--quick", action="store_true", help="the same (one 20 s run)")
    parser.parse_args(argv)
    out = ["# Real data: Franka Panda (Gaz et al. 2019), defaults", ""]
    if not DATA.exists():
        print("\n".join([*out, "skipped: ../shared/external/panda-gaz2019 is absent"]))
        return 0
    example = panda_example()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        whole, ident, valid = folder / "panda.mcap", folder / "ident.mcap", folder / "valid.mcap"
        example.write_log(whole)
        example.write_log(ident, stop=0.75)
        example.write_log(valid, start=0.75)

        result = analyze_log(whole, AnalysisOptions(), OutputRequest())
        (limb,) = result.analysis.limbs.values()
        base = limb.base
        leading = [base.standard_names[i] for i in base.independent]
        n_friction = sum(name.startswith("panda_joint") for name in leading)
        outcome = limb.methods[METHOD]
        assert outcome.holdout_rms is not None and limb.torque_rms is not None
        assert outcome.holdout_rms_all is not None and limb.torque_rms_all is not None

        def overall(error: np.ndarray, torque: np.ndarray) -> float:
            return float(np.sqrt(np.sum(error**2) / np.sum(torque**2)))

        selection = [w for w in result.analysis.warnings if "`min_speed`" in w]
        offset_note = [w for w in limb.warnings if w.startswith("friction offset")]
        terms = ", ".join(limb.dynamics.regressor.friction.terms)
        out += [
            "## 1. The whole run, `legid-analyze panda.mcap` (defaults)", "",
            f"- {len(leading)} base parameters: {len(leading) - n_friction} inertial (Gaz et "
            f"al.: 43) + {n_friction} friction ({terms} per joint); condition number of "
            f"{METHOD}: {outcome.result.condition_numbers[0]:.1f} (Gaz et al.: 121.9)",
            f"- {offset_note[0] if offset_note else 'friction offset fo not added'}",
            f"- sample selection: {selection[0] if selection else 'strict (no relaxation)'}",
            f"- held-out (last 25 %) torque error of {METHOD}, overall "
            f"√Σerror²/√Στ²: moving samples {_pct(overall(outcome.holdout_rms, limb.torque_rms))}"
            f", every sample {_pct(overall(outcome.holdout_rms_all, limb.torque_rms_all))} "
            "(against the filtered torque)", "",
            "## 2. Identification on the first three quarters, validation on the last", "",
            "Measured torque (the sensor's readings, not filtered), overall relative error "
            "√Σerror²/√Στ² over every sample (and over the samples identification would use); "
            "per joint, the error RMS as % of that joint's torque RMS over every sample.", "",
            "| friction | part | " + " | ".join(f"j{i}" for i in range(1, 8))
            + " | overall, every sample | overall, moving |",
            "|---|---|" + "---|" * 9,
        ]
        for k, (label, friction) in enumerate((
                ("default (fv, fc; fo from the data)", FrictionModel.default()),
                ("fv, fc (fixed)", FrictionModel()),
                ("fv, fc, fo (fixed)", FrictionModel(offset=True)))):
            params = folder / f"ident_{k}.json"
            analyze_log(ident, AnalysisOptions(holdout=0.0, friction=friction),
                        OutputRequest(json=str(params)))
            for part, log in (("identification (first 3/4)", ident),
                              ("validation (last 1/4)", valid)):
                got = analyze_log(log, AnalysisOptions(methods=()),
                                  OutputRequest(params=str(params)))
                assert got.validation is not None
                v = got.validation["panda"][METHOD]
                per_joint = " | ".join(f"{100 * e / t:.1f}"
                                       for e, t in zip(v.error_rms, v.torque_rms, strict=True))
                out.append(f"| {label} | {part} | {per_joint} | {_pct(v.relative)} | "
                           f"{_pct(overall(v.error_rms_moving, v.torque_rms_moving))} |")
        out += ["", "Gaz et al. publish 1.41 % (their identification data, their sigmoid "
                "friction model).", "",
                "## 3. First-moment base coefficients [kg·m] against Gaz et al.'s Table III", "",
                "legid: the whole run, defaults, ±1σ. Both bases regroup the same terms onto "
                "these twelve first moments (the expressions are identical); legid's inertia "
                "coefficients are about the joint frame, Gaz's about the centre of mass, so "
                "those are not compared.", "",
                "| coefficient | legid direct | Gaz π̂R−E | Gaz π̂CLS |", "|---|---|---|---|"]
        values = dict(zip(leading, outcome.result.estimates, strict=True))
        sigmas = dict(zip(leading, outcome.result.std_errors, strict=True))
        for lead, expression, re_value, cls_value in GAZ_FIRST_MOMENTS:
            got_value = values.get(lead)
            cell = "—" if got_value is None else f"{got_value:.4f} ± {sigmas[lead]:.4f}"
            out.append(f"| {expression} | {cell} | {re_value:.4f} | {cls_value:.4f} |")
    print("\n".join(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
