"""Real data (issue 14 item 7): the Franka Panda run of Gaz et al. 2019, written to the log
contract by ``examples/panda_gaz2019.py``, analyzed with the default options. Skips when
``../shared/external/panda-gaz2019`` is absent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from benchmarks.bench_real_data import panda_example
from legid import AnalysisOptions
from legid.command import OutputRequest, analyze_log

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "external" / "panda-gaz2019"
#: Gaz et al. 2019: 43 base inertial coefficients of the Panda (Table III).
GAZ_BASE_INERTIAL = 43
#: The issue's target: on the last quarter, with parameters from the first three quarters,
#: overall relative torque error over every sample (Gaz et al. publish 1.41 % on their data).
TARGET_RELATIVE = 0.03

pytestmark = pytest.mark.skipif(not DATA.exists(), reason="shared/external/panda-gaz2019 absent")


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    example = panda_example()
    folder = tmp_path_factory.mktemp("panda")
    out = {"whole": folder / "panda.mcap", "ident": folder / "ident.mcap",
           "valid": folder / "valid.mcap"}
    assert example.write_log(out["whole"]) == 20544
    example.write_log(out["ident"], stop=0.75)
    example.write_log(out["valid"], start=0.75)
    return out


def test_the_converter_refuses_bad_arguments(tmp_path: Path) -> None:
    example = panda_example()
    with pytest.raises(SystemExit) as err:
        example.main(["--out", str(tmp_path / "x.mcap"), "--from", "0.8", "--to", "0.5"])
    assert err.value.code == 2
    with pytest.raises(SystemExit) as err:
        example.main(["--out", str(tmp_path / "x.mcap"), "--data", str(tmp_path)])
    assert err.value.code == 2
    assert not (tmp_path / "x.mcap").exists()


def test_defaults_analyze_the_panda_with_gaz_base_count(logs: dict[str, Path]) -> None:
    result = analyze_log(logs["whole"], AnalysisOptions(), OutputRequest())
    (limb,) = result.analysis.limbs.values()
    assert limb.limb.joints == tuple(f"panda_joint{i}" for i in range(1, 8))
    base = limb.base
    leading = [base.standard_names[i] for i in base.independent]
    inertial = [name for name in leading if not name.startswith("panda_joint")]
    assert len(inertial) == GAZ_BASE_INERTIAL
    # The torque sensors' offsets: the data show them, so fo joins fv, fc (Gaz: 43 + 21).
    assert limb.dynamics.regressor.friction.terms == ("fv", "fc", "fo")
    assert any(w.startswith("friction offset fo added on limb panda") for w in limb.warnings)
    assert limb.friction_offset is not None and limb.friction_offset["included"] is True
    assert len(leading) == GAZ_BASE_INERTIAL + 3 * 7
    # Each joint's equation where that joint moves: the 0.9 s window's margin around its own
    # reversals leaves every joint more than the relaxation's 30 % of the samples.
    assert limb.joint_moving_fraction is not None
    assert np.all(limb.joint_moving_fraction > 0.3)


def test_validation_on_the_last_quarter(logs: dict[str, Path], tmp_path: Path) -> None:
    params = tmp_path / "ident.json"
    analyze_log(logs["ident"], AnalysisOptions(holdout=0.0), OutputRequest(json=str(params)))
    result = analyze_log(logs["valid"], AnalysisOptions(methods=()),
                         OutputRequest(params=str(params)))
    assert result.validation is not None
    direct = result.validation["panda"]["direct"]
    assert direct.n_samples > 4900
    assert np.all(direct.error_rms < direct.torque_rms)
    assert direct.relative <= TARGET_RELATIVE
