"""The IMU-bias re-runs' rows made from the measured ones (``legid.variant_rows``) give the
analysis that evaluates every shifted row with pinocchio, sample by sample (the former path,
forced here), to round-off: every method's estimates and standard errors (which hold the bias
term) to 1e-9 relative."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legid import Analysis, AnalysisOptions, analyze
from legid.imu_bias import ImuBiasShift
from legid.variant_rows import ShiftedRows


def _assert_same(fast: Analysis, slow: Analysis, plain: Analysis) -> None:
    for method, outcome in slow.limbs["LF"].methods.items():
        a, b = fast.limbs["LF"].methods[method].result, outcome.result
        np.testing.assert_allclose(a.estimates, b.estimates, rtol=1e-9, atol=0)
        np.testing.assert_allclose(a.std_errors, b.std_errors, rtol=1e-9, atol=0)
        # The bias term is in these standard errors: without it some are much smaller.
        assert np.max(a.std_errors / plain.limbs["LF"].methods[method].result.std_errors) > 1.2


def test_accelerometer_shifts(realistic_hang: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Rows + G(q)·b equal the rows evaluated with the shifted specific force."""
    options = AnalysisOptions(limbs=("LF",), imu_bias_std=(0.0, 0.05))
    fast = analyze(realistic_hang, options)
    plain = analyze(realistic_hang, AnalysisOptions(limbs=("LF",), imu_bias_std=(0.0, 0.0)))
    monkeypatch.setattr(ImuBiasShift, "specific_force_offset", lambda self: None)
    _assert_same(fast, analyze(realistic_hang, options), plain)


def test_gyro_shifts(realistic_hang: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Inverse-dynamics rows from the discrete-momentum terms equal the evaluated ones (the IMU
    per sample: a still body's model has no gyro for a shift to move)."""
    options = AnalysisOptions(limbs=("LF",), imu_bias_std=(0.005, 0.0), still_body="off")
    shared: list[bool] = []
    init = ShiftedRows.__init__

    def spy(self: ShiftedRows, *args: object, **kwargs: object) -> None:
        init(self, *args, **kwargs)  # type: ignore[arg-type]
        shared.append(self.share)

    monkeypatch.setattr(ShiftedRows, "__init__", spy)
    fast = analyze(realistic_hang, options)
    assert shared == [True]  # the realistic log's velocities are backward differences

    def evaluated(self: ShiftedRows, *args: object, **kwargs: object) -> None:
        init(self, *args, **kwargs)  # type: ignore[arg-type]
        self.share = False

    monkeypatch.setattr(ShiftedRows, "__init__", evaluated)
    slow = analyze(realistic_hang, options)
    plain = analyze(realistic_hang, AnalysisOptions(limbs=("LF",), imu_bias_std=(0.0, 0.0),
                                                    still_body="off"))
    _assert_same(fast, slow, plain)
