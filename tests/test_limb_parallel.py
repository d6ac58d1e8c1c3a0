"""The limbs of one log in forked workers (whole or streamed) give the serial run's results bit
for bit, and a worker's error is the analysis's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legid import AnalysisOptions, limb_parallel
from legid.blocks import Block
from legid.errors import IdentificationError
from legid.limb_identification import LimbIdentifier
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


@pytest.mark.skipif(not can_fork(), reason="limbs run in forked workers on Linux only")
@pytest.mark.parametrize("feed_from_parent", [True, False], ids=["fed", "reading"])
def test_streamed_parallel_limbs_equal_serial(realistic_hang: Path, feed_from_parent: bool,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    # Three 4096-sample blocks, the IMU-bias re-runs and the encoder correction on: the workers
    # (forked, they inherit the choice) see the serial run's blocks in the serial run's order.
    monkeypatch.setattr(limb_parallel, "FEED_FROM_PARENT", feed_from_parent)
    options = AnalysisOptions(stream="on", block_samples=4096, limbs=("LF", "RH", "LH"),
                              imu_bias_std=(1e-3, 1e-2))
    serial = analyze(realistic_hang, options, jobs=1)
    parallel = analyze(realistic_hang, options, jobs=2)
    assert serial.streamed and serial.n_samples > 2 * 4096
    # Pass 1's blocks were conditioned in workers too (legid.block_parallel): the same survey.
    assert parallel.n_samples == serial.n_samples
    assert parallel.setup.n_identification == serial.setup.n_identification
    assert parallel.setup.encoder_step == serial.setup.encoder_step
    assert list(parallel.limbs) == list(serial.limbs) == ["LF", "RH", "LH"]
    for name, limb in serial.limbs.items():
        other = parallel.limbs[name]
        assert set(other.methods) == set(limb.methods) and len(limb.methods) == 4
        for method, outcome in limb.methods.items():
            a, b = outcome.result, other.methods[method].result
            np.testing.assert_array_equal(a.estimates, b.estimates)
            np.testing.assert_array_equal(a.std_errors, b.std_errors)
            np.testing.assert_array_equal(outcome.holdout_rms, other.methods[method].holdout_rms)
    assert parallel.warnings == serial.warnings


@pytest.mark.skipif(not can_fork(), reason="limbs run in forked workers on Linux only")
def test_a_streamed_worker_error_is_raised_here(realistic_hang: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    feed = LimbIdentifier.feed

    def failing(self: LimbIdentifier, block: Block) -> None:
        if self.limb.name == "RH" and block.offset > 0:  # the second block, in one worker
            raise IdentificationError("RH: the second block fails")
        feed(self, block)

    monkeypatch.setattr(LimbIdentifier, "feed", failing)
    options = AnalysisOptions(stream="on", block_samples=4096, limbs=("LF", "RH"),
                              methods=("direct",))
    with pytest.raises(IdentificationError, match="the second block fails"):
        analyze(realistic_hang, options, jobs=2)
