"""The limbs of one whole log in forked workers give the serial run's results bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legid import AnalysisOptions
from legid.limb_parallel import can_fork
from legid.pipeline import analyze


@pytest.mark.skipif(not can_fork(), reason="limbs run in forked workers on Linux only")
def test_parallel_limbs_equal_serial(short_hang: Path) -> None:
    options = AnalysisOptions(keep_predictions=True, imu_bias_std=(1e-3, 1e-2))
    serial = analyze(short_hang, options, jobs=1)
    parallel = analyze(short_hang, options, jobs=2)
    assert list(parallel.limbs) == list(serial.limbs) and len(serial.limbs) == 4
    for name, limb in serial.limbs.items():
        other = parallel.limbs[name]
        for method, outcome in limb.methods.items():
            a, b = outcome.result, other.methods[method].result
            np.testing.assert_array_equal(a.estimates, b.estimates)
            np.testing.assert_array_equal(a.std_errors, b.std_errors)
        assert limb.predictions is not None and other.predictions is not None
        for key, torque in limb.predictions.items():
            np.testing.assert_array_equal(torque, other.predictions[key])
    assert parallel.warnings == serial.warnings
