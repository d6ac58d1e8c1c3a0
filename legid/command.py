"""``legid-analyze`` as a typed function: analyze a log, estimate contact forces, write outputs.

:func:`analyze_log` is what the command line calls once it has parsed its arguments
(``legid.cli``); it takes the analysis options and an :class:`OutputRequest` and returns what it
found and wrote. It names options by their Python names; only ``cli.py`` speaks in flags.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from legid.errors import OptionError
from legid.options import DEFAULT_METHODS, METHOD_NAMES, AnalysisOptions, MethodName
from legid.outputs import check_target, probe_writable

if TYPE_CHECKING:
    from legid.analysis import Analysis, LimbAnalysis, Setup
    from legid.contact_forces import FootForces
    from legid.diagnostics import BackgroundRrdWriter
    from legid.parameter_files import LimbParameters
    from legid.pooled import PooledAnalysis
    from legid.validation import Validation


@dataclass(frozen=True)
class OutputRequest:
    """What to write and estimate besides the analysis.

    Attributes:
        json: the JSON document's path, or None.
        rrd: the ``.rrd``'s path, or None.
        rrd_implied: the ``.rrd`` was not asked for explicitly (it goes beside ``json``): a
            streamed log skips it with a note instead of refusing.
        report: the static report's folder, or None.
        params: a ``legid-analyze --json`` file whose parameters give the contact forces.
        identify_swing: with ``params``, identify every limb again on the swing phases found
            from the estimated contact forces.
        contact_method: whose estimates give the contact forces.
        contact_cutoff_hz: low-pass cutoff of the contact forces [Hz] (None: the default).
        force: replace existing outputs.
        in_process: write the ``.rrd`` in this process (no forked writer).
        urdf_out: where to write the robot's URDF with the ``consistent`` estimates' inertials
            and joint friction, or None.
        rrd_full_rate: log every sample in the ``.rrd`` (default: decimated for display).
        mesh_paths: folders the ``.rrd`` may read the robot's meshes from.
    """

    json: str | None = None
    rrd: str | None = None
    rrd_implied: bool = False
    report: str | None = None
    params: str | None = None
    identify_swing: bool = False
    contact_method: MethodName = "eb"
    contact_cutoff_hz: float | None = None
    force: bool = False
    in_process: bool = False
    urdf_out: str | None = None
    rrd_full_rate: bool = False
    mesh_paths: tuple[str, ...] = ()


@dataclass
class CommandResult:
    """What :func:`analyze_log` found and wrote.

    Attributes:
        analysis: the analysis (of the swing phases with ``identify_swing``).
        contact_forces: foot -> estimated contact forces, or None.
        written: one line per output written (``"results: out.json"``).
        notes: what was skipped and why.
        validation: with ``params``: limb -> method -> the parameters' torque prediction on
            this log (``legid.validation``), else None.
    """

    analysis: Analysis
    contact_forces: dict[str, FootForces] | None
    validation: dict[str, dict[MethodName, Validation]] | None = None
    written: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    pooled: PooledAnalysis | None = None


def analyze_log(
    log: str | os.PathLike[str],
    options: AnalysisOptions,
    request: OutputRequest,
    *,
    on_limb: Callable[[LimbAnalysis], None] | None = None,
    on_start: Callable[[], None] | None = None,
    on_setup: Callable[[Setup], None] | None = None,
    on_writing: Callable[[], None] | None = None,
    jobs: int | None = None,
) -> CommandResult:
    """Analyze ``log``, estimate its contact forces where asked or possible, write the outputs.

    ``on_start`` (the request checked, the work begins), ``on_setup`` (the setup fixed, before
    any limb), ``on_limb`` (each limb as it is done) and
    ``on_writing`` (the analysis done, the outputs next) let a caller show progress; with
    ``identify_swing`` they concern the first analysis (the one that finds the swing phases).
    ``jobs``: processes for the limbs of a whole log (None: the cores).

    Raises:
        OptionError, OutputError: the request cannot work (checked before any work).
        LegidError: the log, the model or the identification fails.
    """
    from legid.pipeline import analyze

    options.validate()
    if jobs is not None and jobs < 1:
        raise OptionError(f"`jobs` must be a number of processes ≥ 1, got {jobs}",
                          option="jobs", value=jobs)
    if not Path(log).exists():
        raise OptionError(f"{log}: no such file or folder: give the path of a log",
                          option="log", value=str(log))
    _check_request(request)
    if request.urdf_out and "consistent" not in options.methods:
        raise OptionError("`urdf_out` writes the consistent method's estimates: add consistent "
                          "to `methods`", option="urdf_out", value=request.urdf_out)
    notes: list[str] = []
    options, request = _settle_streaming(log, options, request, notes)
    _check_outputs(request)
    if options.urdf is not None:  # a bad --urdf is found before the log is read (again later)
        from legid.text_input import read_text_file

        read_text_file(options.urdf, option="urdf", what="a URDF (XML) robot description")
    parameters = None
    if request.params:  # checked before the work, used after it
        from legid.parameter_files import load_parameters

        parameters = load_parameters(request.params, method=request.contact_method)
    if on_start is not None:
        on_start()
    # A streamed log's .rrd is written after the analysis, in one more pass over the log.
    writer = _background_writer(request) if options.stream != "on" else None
    # The .rrd and the report show every method's torque prediction on every sample: the
    # analysis keeps them from the regressor rows it evaluates anyway. A background writer
    # evaluates them itself, on the other core, so then only the report needs them kept.
    options = dataclasses.replace(options, keep_predictions=bool(
        request.report or (request.rrd and writer is None and options.stream != "on")))
    try:
        # Limbs go to the writer as they are done, unless identify_swing replaces them.
        send_limbs = writer is not None and not request.identify_swing

        def limb_done(limb: LimbAnalysis) -> None:
            if send_limbs and writer is not None:
                writer.limb_done(limb)
            if on_limb is not None:
                on_limb(limb)

        analysis = analyze(log, options,
                           on_conditioned=writer.start if writer is not None else None,
                           on_limb=limb_done, on_setup=on_setup, jobs=jobs)
        forces = _contact_forces(analysis, request, parameters, notes)
        if request.identify_swing:
            analysis = _identify_swing(log, options, forces)
        if on_writing is not None:
            on_writing()
        if writer is not None:
            # The .rrd first: a run stopped while the child writes leaves no output at all
            # (not a JSON without its .rrd).
            writer.finish(analysis, forces)
        validation = None
        if request.params and analysis.setup.log.contacts:
            # A walking log's joint torques carry the ground's forces, which the limb model
            # does not predict: its "validation" error would be the contact forces.
            notes.append("validation: not computed (the log's feet touch the ground, so its "
                         "joint torques carry the ground's forces); validate on a log without "
                         "contacts (a hang, an arm)")
        elif request.params:
            from legid.validation import validate

            validation = validate(analysis, request.params)
        result = CommandResult(analysis, forces, notes=notes, validation=validation)
        _write_outputs(result, request, in_process=writer is None)
    finally:
        if writer is not None:
            writer.abort()
    if request.rrd:
        result.written.insert(1 if request.json else 0,
                              f"diagnostics: {request.rrd} (open with `rerun {request.rrd}`)")
    return result


def analyze_logs_command(
    logs: list[str], options: AnalysisOptions, request: OutputRequest, *,
    jobs: int | None = None, scheduler: str | None = None,
) -> CommandResult:
    """Identify every limb from the rows of several logs of one robot together
    (``legid.pooled``), their passes mapped over ``jobs`` processes or a Dask ``scheduler``
    (``legid.parallel``); write the JSON. The every-sample outputs of one log (``rrd``,
    ``report``, ``params``, ``identify_swing``) are refused; the ``.rrd`` implied by ``json``
    is skipped with a note.

    Raises:
        OptionError, OutputError: the request cannot work (checked before any work).
        LegidError: a log, the model or the identification fails, or the logs are not of one
            robot.
    """
    from legid.parallel import runner
    from legid.pooled import analyze_logs

    options.validate()
    _check_request(request)
    wants = [name for name, given in (("rrd", request.rrd and not request.rrd_implied),
                                      ("report", request.report), ("params", request.params),
                                      ("identify_swing", request.identify_swing)) if given]
    if wants:
        listed = ", ".join(f"`{w}`" for w in wants)
        raise OptionError(f"{listed} work(s) on one log, and {len(logs)} logs are pooled: drop "
                          f"{listed} or analyze one log", option=wants[0], value=True)
    notes = []
    if request.rrd:
        notes.append("diagnostics: not written (several logs are pooled; the .rrd shows one "
                     "log)")
    request = dataclasses.replace(request, rrd=None)
    _check_outputs(request)
    work = runner(jobs, scheduler, tasks=len(logs))
    try:
        pooled = analyze_logs(logs, options, runner=work)
    finally:
        work.close()
    result = CommandResult(pooled.analysis, None, notes=notes, pooled=pooled)
    if request.json:
        from legid.json_output import write_json
        from legid.pooled_output import pooled_document

        write_json(pooled_document(pooled), request.json, force=request.force)
        result.written.append(f"results: {request.json}")
    return result


def _check_request(request: OutputRequest) -> None:
    if request.contact_method not in METHOD_NAMES:
        raise OptionError(f"unknown `contact_method` {request.contact_method!r}: expected one "
                          f"of {', '.join(METHOD_NAMES)}", option="contact_method",
                          value=request.contact_method)
    cutoff = request.contact_cutoff_hz
    if cutoff is not None and not (cutoff >= 0 and cutoff < float("inf")):
        raise OptionError(f"`contact_cutoff_hz` must be a finite frequency ≥ 0 [Hz] (0: no "
                          f"filter), got {cutoff}", option="contact_cutoff_hz", value=cutoff)
    if request.identify_swing and not request.params:
        raise OptionError("`identify_swing` needs `params` (parameters identified on another "
                          "log) to find the swing phases", option="identify_swing", value=True)
    if request.params and not Path(request.params).is_file():
        raise OptionError(f"{request.params}: no such file: give a JSON document a previous "
                          "legid-analyze wrote", option="params", value=request.params)


def _check_outputs(request: OutputRequest) -> None:
    """Refuse unusable output paths before any work (exists, folder, symlink, not writable)."""
    targets: list[tuple[str | None, str]] = [
        (request.json, "file"), (request.rrd, "file"), (request.report, "folder"),
        (request.urdf_out, "file")]
    paths = [os.path.abspath(p) for p, _ in targets if p]
    if len(set(paths)) != len(paths):
        raise OptionError("two outputs have the same path: give each its own",
                          option="json", value=request.json)
    for path, kind in targets:
        if path is not None:
            target = check_target(path, force=request.force,
                                  kind="folder" if kind == "folder" else "file")
            probe_writable(target)


def _settle_streaming(log: str | os.PathLike[str], options: AnalysisOptions,
                      request: OutputRequest, notes: list[str]
                      ) -> tuple[AnalysisOptions, OutputRequest]:
    """Options with the stream mode settled (on/off), and the outputs still to write.

    A streamed analysis keeps no whole-log signals: an explicit ``report``, ``params`` or
    ``identify_swing`` is refused. The ``.rrd`` is written after the analysis, block by block
    (``legid.diagnostics.streamed``).
    """
    from legid.streaming import streams

    if not streams(log, options):
        return dataclasses.replace(options, stream="off"), request
    wants = [name for name, given in (("report", request.report), ("params", request.params),
                                      ("identify_swing", request.identify_swing)) if given]
    if wants:
        why = "" if options.stream == "on" else " (it is long: streaming was chosen for it)"
        listed = ", ".join(f"`{w}`" for w in wants)
        raise OptionError(
            f"{listed} need(s) the whole log in memory, and {log} is analyzed block by "
            f"block{why}: drop {listed} or analyze it whole (`stream='off'`)",
            option=wants[0], value=True,
        )
    return dataclasses.replace(options, stream="on"), request


def _background_writer(request: OutputRequest) -> BackgroundRrdWriter | None:
    """A forked .rrd writer, or None (no .rrd, no fork on this platform, or in-process
    writing asked for)."""
    if request.rrd is None or request.in_process:
        return None
    from legid.diagnostics import BackgroundRrdWriter, can_write_in_background

    if not can_write_in_background():
        return None
    return BackgroundRrdWriter(request.rrd, force=request.force,
                               mesh_paths=request.mesh_paths, full_rate=request.rrd_full_rate)


def _contact_forces(analysis: Analysis, request: OutputRequest,
                    parameters: dict[str, LimbParameters] | None, notes: list[str]
                    ) -> dict[str, FootForces] | None:
    """Foot contact forces: with ``params``, or with the log's own identification when the log
    has true contact wrenches to compare with (not for a streamed log: they need every
    sample)."""
    from legid.contact_forces import DEFAULT_CUTOFF_HZ, estimate_contact_forces

    if analysis.streamed:  # params was refused before the analysis
        if analysis.setup.log.contacts:
            notes.append("contact forces: not estimated (the log was analyzed block by block; "
                         "`stream='off'` estimates them)")
        return None
    if not (analysis.setup.log.has_imu or analysis.setup.log.contacts):
        # A fixed base (no IMU, no contact wrenches: an arm, a leg on a bench): no contacts.
        return None
    if parameters is None and not (analysis.setup.log.contacts
                                   and request.contact_method in analysis.options.methods):
        return None
    cutoff = (DEFAULT_CUTOFF_HZ if request.contact_cutoff_hz is None
              else request.contact_cutoff_hz)
    return estimate_contact_forces(analysis, parameters, method=request.contact_method,
                                   cutoff_hz=cutoff)


def _identify_swing(log: str | os.PathLike[str], options: AnalysisOptions,
                    forces: dict[str, FootForces] | None) -> Analysis:
    """Re-analyze the log identifying each limb on its swing phases only."""
    from legid.contact_forces import swing_windows
    from legid.pipeline import analyze

    if forces is None:
        raise OptionError("`identify_swing` needs `params` to find the swing phases",
                          option="identify_swing", value=True)
    swing = dataclasses.replace(options, methods=options.methods or DEFAULT_METHODS,
                                sample_windows=swing_windows(forces))
    return analyze(log, swing)


def _write_outputs(result: CommandResult, request: OutputRequest, *, in_process: bool) -> None:
    """Write the JSON, the .rrd when ``in_process`` and the report."""
    from legid.json_output import to_document, write_json

    analysis, forces = result.analysis, result.contact_forces
    rrd_here = bool(request.rrd and in_process)
    if rrd_here and analysis.streamed and request.rrd is not None:
        # Read again block by block; first, as the forked writer's: a run stopped while the
        # .rrd is written leaves no JSON without its .rrd.
        from legid.diagnostics import write_rrd

        write_rrd(analysis, request.rrd, force=request.force, mesh_paths=request.mesh_paths,
                  full_rate=request.rrd_full_rate)
        rrd_here = False
    if request.json:
        write_json(to_document(analysis, contact_forces=forces, validation=result.validation),
                   request.json, force=request.force)
        result.written.append(f"results: {request.json}")
    if request.urdf_out:
        from legid.urdf_writer import write_analysis_urdf

        written = write_analysis_urdf(analysis, request.urdf_out, force=request.force)
        result.written.append(f"identified URDF: {request.urdf_out}")
        result.notes.extend(f"identified URDF: {w}" for w in written.warnings)
    if rrd_here or request.report:
        from legid.predictions import predict_torques

        predictions = predict_torques(analysis)
        if rrd_here and request.rrd is not None:
            from legid.diagnostics import write_rrd

            write_rrd(analysis, request.rrd, force=request.force, predictions=predictions,
                      contact_forces=forces, mesh_paths=request.mesh_paths,
                      full_rate=request.rrd_full_rate)
        if request.report:
            from legid.report import write_report

            page = write_report(analysis, request.report, force=request.force,
                                predictions=predictions, contact_forces=forces)
            result.written.append(f"report: {page}")


__all__ = ["CommandResult", "OutputRequest", "analyze_log", "analyze_logs_command"]
