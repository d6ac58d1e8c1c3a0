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
    from legid.bias_agreement import Agreement
    from legid.limb_parallel import streamed_limbs, whole_log_limbs

    # The limbs' b̂ are checked against each other once they are solved, before their held-out
    # rows: when they disagree every limb is solved again with `accel_bias='off'`.
    check = setup.options.accel_bias == "auto" and len(limb_identifiers) >= 2  # as resolved
    agreement = Agreement() if check else None
    if whole is not None:
        block = next(iter(log.blocks()))  # a whole log is one block
        analyses = whole_log_limbs(block, limb_identifiers, jobs=jobs,
                                   predictions=options.keep_predictions, agreement=agreement)
    else:
        analyses = streamed_limbs(log.blocks, limb_identifiers, jobs=jobs, agreement=agreement)
    for analysis in analyses:
        _collect(analysis, results, warnings, on_limb)
    if agreement is None or agreement.reason is None:
        return Analysis(setup, results, tuple(warnings), whole)
    off = dataclasses.replace(setup, options=dataclasses.replace(setup.options, accel_bias="off"))
    return Analysis(off, results, (agreement.reason, *warnings), whole)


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
