"""``analyze()``: the analysis stages top to bottom, the same for a whole log and a long one.

A log is a source of blocks of conditioned signals (``legid.blocks``): one block that spans it
(:class:`~legid.whole_log.WholeLogBlocks`), or, for long indexed MCAP logs, consecutive blocks
read by time range in bounded memory (:class:`~legid.streaming.StreamedBlocks`). Either goes
through the same stages: the robot model and the limbs (``legid.setup``), pass 1 over the blocks
(``legid.survey``: sample counts, the body-rotation test, each limb's base-parameter
structure), then pass 2, each block fed to every limb's ``LimbIdentifier`` (rows → methods →
held-out validation). Every figure it returns is computed from the log; nothing is cached.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable

from legid.analysis import Analysis, Conditioned, LimbAnalysis, Setup
from legid.log_survey import BlockSource, identifiers, survey_log
from legid.options import AnalysisOptions
from legid.parallel import default_jobs


def analyze(
    path: str | os.PathLike[str],
    options: AnalysisOptions | None = None,
    *,
    on_conditioned: Callable[[Setup, Conditioned], None] | None = None,
    on_limb: Callable[[LimbAnalysis], None] | None = None,
    on_setup: Callable[[Setup], None] | None = None,
    jobs: int | None = 1,
) -> Analysis:
    """Identify the base parameters of every limb of the robot in the log at ``path``.

    Args:
        path: the log (MCAP, rosbag2 folder, ROS 1 bag).
        options: what to do (default: every limb, every method).
        on_conditioned: called once the setup is fixed, before identification, with the whole
            log's signals (not called when the log is streamed: there are none).
        on_limb: called with each limb's analysis as soon as it is done.
        on_setup: called once the setup is fixed (the log read, the samples counted), before
            any limb is identified, for a whole log and a streamed one alike (progress).
        jobs: processes for the limbs (``legid.limb_parallel``) and for a streamed log's
            survey blocks (``legid.block_parallel``); None: the cores, 1: this one. The results
            do not depend on it.
    Raises:
        RecordingError, ModelError, SignalError, IdentificationError, OptionError: with a
            one-line message saying what was expected, what was found and what to do.
    """
    options = options or AnalysisOptions()
    options.validate()
    jobs = jobs or default_jobs()
    log = survey_log(path, options, jobs=jobs)
    assert log.source is not None
    whole = log.source.whole
    setup = log.setup
    if on_setup is not None:
        on_setup(setup)
    if on_conditioned is not None and whole is not None:
        on_conditioned(setup, whole)
    limb_identifiers = identifiers(log, keep_rows=options.keep_predictions and whole is not None)
    warnings = list(log.warnings)
    results: dict[str, LimbAnalysis] = {}
    if not limb_identifiers:
        return Analysis(setup, results, tuple(warnings), whole)
    from legid.limb_parallel import streamed_limbs, whole_log_limbs

    if whole is not None:
        block = next(iter(log.blocks()))  # a whole log is one block
        analyses = whole_log_limbs(block, limb_identifiers, jobs=jobs,
                                   predictions=options.keep_predictions)
    else:
        analyses = streamed_limbs(log.blocks, limb_identifiers, jobs=jobs)
    if setup.options.accel_bias != "auto" or len(limb_identifiers) < 2:  # as resolved
        for analysis in analyses:
            _collect(analysis, results, warnings, on_limb)
        return Analysis(setup, results, tuple(warnings), whole)
    done = list(analyses)  # the limbs' b̂ are checked against each other first
    reason = _bias_disagreement(done)
    if reason is not None:
        del log, whole, done, analyses, limb_identifiers  # the second analysis reads it anew
        again = analyze(path, dataclasses.replace(options, accel_bias="off"), on_limb=on_limb,
                        jobs=jobs)
        return dataclasses.replace(again, warnings=(reason, *again.warnings))
    for analysis in done:
        _collect(analysis, results, warnings, on_limb)
    return Analysis(setup, results, tuple(warnings), whole)


def _bias_disagreement(analyses: list[LimbAnalysis]) -> str | None:
    """Why the limbs' accelerometer-bias estimates disagree in some row form, or None."""
    from legid.bias_agreement import disagreement

    forms = {form for analysis in analyses for form in analysis.accel_bias}
    for form in sorted(forms):
        reason = disagreement(a.accel_bias[form] for a in analyses if form in a.accel_bias)
        if reason is not None:
            return reason
    return None


def _collect(analysis: LimbAnalysis, results: dict[str, LimbAnalysis], warnings: list[str],
             on_limb: Callable[[LimbAnalysis], None] | None) -> None:
    """File a finished limb: into ``results``, its warnings (prefixed with the limb and the
    method) into ``warnings``, then ``on_limb``."""
    name = analysis.limb.name
    results[name] = analysis
    warnings.extend(f"{name}: {w}" for w in analysis.warnings)
    for method, outcome in analysis.methods.items():
        warnings.extend(f"{name} {method}: {w}" for w in outcome.result.warnings)
    if on_limb is not None:
        on_limb(analysis)


__all__ = ["BlockSource", "analyze"]
