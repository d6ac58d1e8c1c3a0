"""The per-limb state of a ``legid.pipeline.analyze`` run, for methods not yet in the pipeline.

``analyze_limbs(path, options)`` runs the whole-log analysis and keeps, per limb, what the
pipeline built: the accumulator of inverse-dynamics rows (with its error Grams), the base
parameters, the regressor and ``direct``'s result, so that a new method can be fitted to exactly
the rows ``direct`` was, and its held-out torques computed on the same samples. It wraps
``legid.pipeline.identifiers`` for the duration of the call (the pipeline exposes no hook for
the accumulators yet); it is test and benchmark scaffolding until the method is registered.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

import legid.pipeline as pipeline
from legid.analysis import Analysis
from legid.base_parameters import BaseParameters
from legid.identification import LimbAccumulator, MethodResult, predict
from legid.limb_identification import LimbIdentifier
from legid.options import AnalysisOptions
from legid.regressors import LimbRegressor
from legid.sample_selection import usable_samples

FloatArray = NDArray[np.float64]


@dataclass
class LimbRun:
    """One limb of an analysis, with the pipeline's state.

    Attributes:
        accumulator: inverse-dynamics rows of the identification part (direct's).
        base: the base parameters; regressor: the limb regressor.
        direct: direct's result (with the IMU-bias term when the options ask for it).
        truth: (p,) the recording's true standard parameters, or None.
        torque_rms: (n,) held-out torque RMS [N·m], or None.
        direct_holdout: (n,) direct's held-out torque error RMS [N·m], or None.
    """

    identifier: LimbIdentifier
    analysis: Analysis
    accumulator: LimbAccumulator
    base: BaseParameters
    regressor: LimbRegressor
    direct: MethodResult
    truth: FloatArray | None
    torque_rms: FloatArray | None
    direct_holdout: FloatArray | None

    def holdout_rms(self, base_values: FloatArray) -> FloatArray:
        """(n,) held-out torque error RMS [N·m] of base parameters (n_b,), on the samples the
        pipeline validates ``direct`` on."""
        analysis = self.analysis
        signals = analysis.whole("held-out torques").signals
        dynamics = self.identifier.dynamics
        mask = usable_samples(signals, dynamics.columns, limb=dynamics.limb.name,
                              options=analysis.options, rate_hz=analysis.setup.rate_hz)
        mask[: analysis.n_identification] = False  # (N, n): each joint's own rows
        index = np.flatnonzero(mask.any(axis=1))
        columns = dynamics.columns
        tau = signals.tau[index][:, columns]
        error = np.zeros(len(columns))
        for start in range(0, index.size, 4096):
            rows = index[start : start + 4096]
            W_b = dynamics.base_rows(signals, rows)
            miss = tau[start : start + rows.size] - predict(W_b, base_values)
            error += np.sum(np.where(mask[rows], miss, 0.0) ** 2, axis=0)
        return np.asarray(np.sqrt(error / np.maximum(mask.sum(axis=0), 1)))


@contextlib.contextmanager
def _captured() -> Iterator[dict[str, LimbIdentifier]]:
    got: dict[str, LimbIdentifier] = {}
    original = pipeline.identifiers

    def keep(*args: object, **kwargs: object) -> list[LimbIdentifier]:
        made = original(*args, **kwargs)  # type: ignore[arg-type]
        got.update((identifier.limb.name, identifier) for identifier in made)
        return made

    pipeline.identifiers = keep  # type: ignore[assignment]
    try:
        yield got
    finally:
        pipeline.identifiers = original


def analyze_limbs(path: str | os.PathLike[str], options: AnalysisOptions
                  ) -> tuple[Analysis, dict[str, LimbRun]]:
    """``analyze(path, options)`` (whole log, ``direct`` included) and every limb's state."""
    methods = options.methods if "direct" in options.methods else (*options.methods, "direct")
    import dataclasses

    options = dataclasses.replace(options, methods=methods, stream="off")
    with _captured() as got:
        analysis = pipeline.analyze(path, options)
    runs: dict[str, LimbRun] = {}
    for name, identifier in got.items():
        accumulator = identifier.variants[0].accumulators["inverse_dynamics"]
        assert identifier.results is not None
        limb = analysis.limbs[name]
        regressor = identifier.dynamics.regressor
        log_truth = analysis.setup.log.truth
        truth = regressor.true_parameters(log_truth) if log_truth is not None else None
        runs[name] = LimbRun(
            identifier=identifier,
            analysis=analysis,
            accumulator=accumulator,
            base=identifier.dynamics.base,
            regressor=regressor,
            direct=identifier.results["direct"],
            truth=truth,
            torque_rms=limb.torque_rms,
            direct_holdout=limb.methods["direct"].holdout_rms,
        )
    return analysis, runs
