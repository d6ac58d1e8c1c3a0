"""One identification from several logs of one robot: each log conditioned on its own, the
rows of all of them accumulated per limb.

Pass 1 (:func:`survey_task`) reads, conditions and surveys each log with its own filters,
edges and gaps. The limbs' base parameters are then found once, from the structure samples of
every log together (:func:`pooled_bases`). Pass 2 (:func:`rows_task`) feeds each log's blocks
to deferred limb identifiers, whose accumulators are sufficient statistics of the rows
(``legid.identification.accumulator``): :func:`analyze_logs` pools them per limb, solves every
method once, and evaluates the pooled estimates on each log's held-out part. Both passes are
maps over the logs, through a :class:`~legid.parallel.Runner` (serial, local processes, Dask);
the answer does not depend on which.
"""

from __future__ import annotations

import copy
import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.analysis import Analysis, LimbAnalysis, Setup
from legid.base_parameters import BaseParameters
from legid.errors import IdentificationError, RecordingError
from legid.identification import LimbAccumulator
from legid.limb_identification import LimbIdentifier, Variant, solve_variants
from legid.log_paths import local_copy
from legid.log_survey import SurveyedLog, excitation_warnings, survey_log, with_friction
from legid.options import AnalysisOptions
from legid.parallel import Runner, SerialRunner
from legid.sampling import StructureValues

FloatArray = NDArray[np.float64]

#: The pooled structure sample keeps at most this many samples per limb (every j-th).
STRUCTURE_SAMPLES = 8000


@dataclass(frozen=True)
class PooledAnalysis:
    """The answer of :func:`analyze_logs`.

    Attributes:
        analysis: the pooled identification: every log's rows (its ``setup`` is the first
            log's, with the sample counts and durations of all logs; ``setup.source`` lists
            them); its held-out errors are over every log's held-out part.
        logs: per log, the setups and its limbs evaluated with the pooled estimates (the
            held-out errors of that log alone).
    """

    analysis: Analysis
    logs: tuple[Analysis, ...]

    @property
    def sources(self) -> tuple[str, ...]:
        return tuple(log.source for log in self.logs)


def survey_task(path: str, options: AnalysisOptions) -> SurveyedLog:
    """Pass 1 of one log (a task: picklable arguments and result); a URL is read through
    fsspec (``legid.log_paths.local_copy``)."""
    with local_copy(path) as local:
        log = survey_log(local, options)
    if local != path:
        log.setup = dataclasses.replace(
            log.setup, log=dataclasses.replace(log.setup.log, source=path))
    return log


def rows_task(log: SurveyedLog, bases: dict[str, BaseParameters]) -> list[LimbIdentifier]:
    """Pass 2 of one log: its rows in deferred identifiers with the pooled base parameters."""
    identifiers = [
        LimbIdentifier(log.setup, log.equations[name].with_base(base),
                       warnings=_excitation(log, name), deferred=True,
                       level=log.levels.get(name, ("margin", None))[0],
                       every_level=log.every_levels.get(name, "margin"))
        for name, base in bases.items()
    ]
    if identifiers:
        with local_copy(log.setup.source) as local:
            for block in log.blocks(local):
                for identifier in identifiers:
                    identifier.feed(block)
    return identifiers


def _excitation(log: SurveyedLog, limb: str) -> tuple[str, ...]:
    """The limb's excitation warnings in this log; too few moving samples is one more (the
    other logs may excite the limb)."""
    try:
        return tuple(excitation_warnings(log, limb))
    except IdentificationError as err:
        return (f"{os.path.basename(log.setup.source)}: {err}",)


def check_same_robot(logs: Sequence[SurveyedLog]) -> None:
    """Refuse logs of different robots: other joints, limbs or kinematics.

    Raises:
        RecordingError: naming the first log that differs and how.
    """
    first = logs[0].setup
    for log in logs[1:]:
        setup = log.setup
        why = _difference(first, setup)
        if why:
            raise RecordingError(
                f"{setup.source} is not a log of the robot of {first.source} ({why}): pool "
                "only logs of one robot, or analyze them one by one", path=setup.source)


def _difference(a: Setup, b: Setup) -> str | None:
    if a.joint_names != b.joint_names:
        return f"joints {', '.join(b.joint_names)} instead of {', '.join(a.joint_names)}"
    limbs_a = [(limb.name, limb.joints) for limb in a.limbs]
    limbs_b = [(limb.name, limb.joints) for limb in b.limbs]
    if limbs_a != limbs_b:
        return "other limbs"
    ma, mb = a.model.pinocchio_model, b.model.pinocchio_model
    if list(ma.names) != list(mb.names):
        return "other joints in its URDF"
    for j in range(1, ma.njoints):
        if ma.joints[j].shortname() != mb.joints[j].shortname():
            return f"joint {ma.names[j]} is of another type"
        if not np.allclose(ma.jointPlacements[j].homogeneous, mb.jointPlacements[j].homogeneous,
                           rtol=0.0, atol=1e-9):
            return f"joint {ma.names[j]} sits elsewhere in its URDF"
    if a.options.friction != b.options.friction:
        return "another friction model"
    return None


def same_friction(logs: Sequence[SurveyedLog]) -> list[SurveyedLog]:
    """The logs with one friction model per limb: ``fo`` on a limb when the offset test of any
    of them added it (``legid.friction_offset``), so that their rows share their columns."""
    out = list(logs)
    for name in logs[0].equations if logs else ():
        models = {log.equations[name].regressor.friction for log in logs}
        if len(models) < 2:
            continue
        offset = next(m for m in models if m.offset)
        for k, log in enumerate(out):
            equations = {**log.equations, name: with_friction(log.equations[name], offset)}
            out[k] = dataclasses.replace(log, equations=equations)
    return out


def pooled_bases(logs: Sequence[SurveyedLog]) -> dict[str, BaseParameters]:
    """Each limb's base parameters from the structure samples of every log (the body rotates
    when it rotates in any of them)."""
    rotates = any(log.setup.body_rotates for log in logs)
    out: dict[str, BaseParameters] = {}
    for name, equations in logs[0].equations.items():
        parts = [values for log in logs if (values := log.structure(name)) is not None]
        values = StructureValues.concatenate(parts)
        size = values.q.shape[0]
        stride = 1
        while size > stride * STRUCTURE_SAMPLES:
            stride *= 2
        keep = np.zeros(size, dtype=bool)
        keep[::stride] = True
        out[name] = equations.find_base(values.take(keep), body_rotates=rotates).base
    return out


def _pooled_setup(logs: Sequence[SurveyedLog]) -> Setup:
    first = logs[0].setup
    truths = [log.setup.log.truth for log in logs]
    same_truth = all(t == truths[0] for t in truths)
    names = " + ".join(os.path.basename(log.setup.source) for log in logs)
    facts = dataclasses.replace(first.log, source=names,
                                truth=truths[0] if same_truth else None)
    return dataclasses.replace(
        first, log=facts,
        n_samples=sum(log.setup.n_samples for log in logs),
        n_identification=sum(log.setup.n_identification for log in logs),
        duration_s=sum(log.setup.duration_s for log in logs),
        body_rotates=any(log.setup.body_rotates for log in logs), block_samples=None)


def _pool_limb(identifiers: list[LimbIdentifier], setup: Setup) -> LimbAnalysis:
    """Solve one limb from every log's accumulators; hand the results to each log's
    identifier; the pooled limb analysis (held-out sums over all logs)."""
    first = identifiers[0]
    forms = tuple(first.variants[0].accumulators)

    def pooled_variant(variant: Variant, parts: list[Variant]) -> Variant:
        # shifted runs are solved plain (``solve_variants``): no error Grams from the
        # nominal rows of the other logs either
        return Variant(variant.shift, {form: LimbAccumulator.pooled(
            [part.accumulators[form] for part in parts], errors=variant.shift is None)
            for form in forms})

    # The residual IMU bias of each log is its own (a calibration per session): each shifted
    # run shifts one log's motion, the others' stay nominal, so the covariance sums the
    # logs' independent contributions.
    nominal = [ident.variants[0] for ident in identifiers]
    variants = [pooled_variant(nominal[0], nominal)]
    for k, ident in enumerate(identifiers):
        for shifted in ident.variants[1:]:
            variants.append(pooled_variant(shifted, [shifted if i == k else part
                                                     for i, part in enumerate(nominal)]))
    results = solve_variants(variants, setup.options.methods, first.dynamics.base,
                             errors_in_variables=any(i.variance is not None for i in identifiers),
                             prior=first.prior)
    for ident in identifiers:
        ident.finish(results)
    pooled = copy.copy(first)
    pooled.setup = setup
    pooled.results = results
    pooled.warnings = list(dict.fromkeys(w for i in identifiers for w in i.warnings))
    pooled._moving = np.sum([i._moving for i in identifiers], axis=0)
    n, tau_sq = np.zeros(len(first.limb.joints), np.int64), np.zeros(len(first.limb.joints))
    error_sq: dict[str, FloatArray] = {}
    for ident in identifiers:
        n_i, tau_i, err_i = ident.holdout_sums()
        n, tau_sq = n + n_i, tau_sq + tau_i
        for name, e in err_i.items():
            error_sq[name] = error_sq.get(name, 0.0) + e
    pooled.with_holdout_sums(n, tau_sq, error_sq)
    return pooled.result()


def survey_logs(paths: Sequence[str | os.PathLike[str]], options: AnalysisOptions,
                runner: Runner) -> list[SurveyedLog]:
    """Pass 1 of every log, mapped through ``runner``."""
    return runner.map(survey_task, [(os.fspath(p), options) for p in paths])


def rows_of(logs: Sequence[SurveyedLog], bases: Sequence[dict[str, BaseParameters]],
            runner: Runner) -> list[list[LimbIdentifier]]:
    """Pass 2 of every log (``bases[k]`` for ``logs[k]``), mapped through ``runner``."""
    return runner.map(rows_task, list(zip(logs, bases, strict=True)))


def alone(identifier: LimbIdentifier) -> LimbAnalysis:
    """The limb from one log's deferred identifier alone: its own accumulators solved, its
    held-out part evaluated (the identifier is left as it was)."""
    own = copy.copy(identifier)
    own.finish(solve_variants(own.variants, own.setup.options.methods, own.dynamics.base,
                              errors_in_variables=own.variance is not None, prior=own.prior))
    return own.result()


def pool(logs: Sequence[SurveyedLog], rows: Sequence[list[LimbIdentifier]]) -> PooledAnalysis:
    """The pooled identification of one robot's logs from their pass-2 identifiers."""
    setup = _pooled_setup(logs)
    limbs: dict[str, LimbAnalysis] = {}
    per_log: list[dict[str, LimbAnalysis]] = [{} for _ in logs]
    for i, ident in enumerate(rows[0]):
        name = ident.limb.name
        identifiers = [log_rows[i] for log_rows in rows]
        limbs[name] = _pool_limb(identifiers, setup)
        for k, each in enumerate(identifiers):
            per_log[k][name] = each.result()
    warnings: list[str] = []
    for log in logs:
        warnings.extend(f"{os.path.basename(log.setup.source)}: {w}" for w in log.warnings)
    for name, limb in limbs.items():
        warnings.extend(f"{name}: {w}" for w in limb.warnings)
        for method, outcome in limb.methods.items():
            warnings.extend(f"{name} {method}: {w}" for w in outcome.result.warnings)
    analyses = tuple(Analysis(log.setup, limbs_k, log.warnings, None)
                     for log, limbs_k in zip(logs, per_log, strict=True))
    return PooledAnalysis(Analysis(setup, limbs, tuple(dict.fromkeys(warnings)), None), analyses)


def analyze_logs(paths: Sequence[str | os.PathLike[str]], options: AnalysisOptions | None = None,
                 *, runner: Runner | None = None) -> PooledAnalysis:
    """Identify every limb from the rows of all ``paths`` (logs of one robot) together.

    Raises:
        RecordingError: the logs are not of one robot; and whatever one log's analysis raises.
    """
    options = options or AnalysisOptions()
    options.validate()
    runner = runner or SerialRunner()
    logs = survey_logs(paths, options, runner)
    check_same_robot(logs)
    logs = same_friction(logs)
    bases = pooled_bases(logs) if options.methods else {}
    return pool(logs, rows_of(logs, [bases] * len(logs), runner))


__all__ = ["PooledAnalysis", "alone", "analyze_logs", "check_same_robot", "pool", "pooled_bases",
           "rows_of", "rows_task", "same_friction", "survey_logs", "survey_task"]
