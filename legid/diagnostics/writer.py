"""``write_rrd`` and :class:`RrdSession`: every part of the ``.rrd``, written atomically.

A session writes in stages: :meth:`RrdSession.log_inputs` (the robot, raw and filtered
signals, IMU, true contacts: all known once the signals are conditioned),
:meth:`RrdSession.log_limb` (one limb's torque fits and parameters) and
:meth:`RrdSession.log_results` (the remaining limbs, estimated contact forces, the summary and
the blueprint, whose torque views need every limb's prediction series).
:func:`write_rrd` runs them on a finished analysis; :mod:`legid.diagnostics.background` runs
them in another process while the analysis identifies the limbs.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import rerun as rr

from legid.analysis import Analysis, Conditioned, LimbAnalysis, Setup
from legid.diagnostics.blueprint import default_blueprint
from legid.diagnostics.charts import log_limb_parameters, log_summary
from legid.diagnostics.decimation import Display
from legid.diagnostics.paths import check_rrd_target, default_rrd_path
from legid.diagnostics.robot import RobotScene, animate_robot, load_robot
from legid.diagnostics.series import (
    Span,
    log_estimated_contacts,
    log_holdout_marker,
    log_imu,
    log_joint_signals,
    log_torques,
    log_true_contacts,
)
from legid.outputs import AtomicFile
from legid.predictions import LimbPredictions, predict_limb
from legid.recording import Recording

if TYPE_CHECKING:
    from legid.contact_forces import FootForces

APPLICATION_ID = "legid"


class RrdSession:
    """One ``.rrd`` being written: a temporary file beside the target, renamed by
    :meth:`commit` (the target never holds a half-written file)."""

    def __init__(self, path: str | os.PathLike[str], *, force: bool = False,
                 mesh_paths: Sequence[str | os.PathLike[str]] = (),
                 full_rate: bool = False) -> None:
        """Open the temporary file.

        Args:
            path: the ``.rrd`` to create.
            force: replace an existing file.
            mesh_paths: folders meshes may be read from besides the ``urdf`` file's package.
            full_rate: log every sample of the long series (default: decimated for display,
                :mod:`legid.diagnostics.decimation`).
        Raises:
            UsageError: ``path`` exists and ``force`` is False, is a folder, or its folder is
                not writable.
        """
        self.target = check_rrd_target(path, force=force)
        self._out = AtomicFile(self.target, force=force)
        self.temp = str(self._out.temp)
        self.mesh_paths = tuple(os.fspath(p) for p in mesh_paths)
        self.full_rate = full_rate
        self.rec = rr.RecordingStream(APPLICATION_ID, send_properties=False)
        self.rec.save(self.temp)
        self._scene: RobotScene | None = None
        self._span: Span | None = None
        self._robot_warnings: list[str] = []
        self._limbs_logged: set[str] = set()

    def log_robot(self, setup: Setup, recording: Recording) -> None:
        """The recording's name and the robot (what does not move); the motion comes with
        each span (:meth:`log_span`). ``recording``: the whole log, or the first block of a
        streamed one."""
        rec = self.rec
        rec.send_recording_name(Path(setup.source).name)
        self._scene, self._robot_warnings = load_robot(rec, recording, setup.options.urdf,
                                                       self.mesh_paths)

    def log_span(self, setup: Setup, span: Span, *, first: bool) -> None:
        """The robot's motion, raw and filtered joint signals of the limbs to be analyzed, IMU
        signals and true contact forces of one span (``first``: the log's first, which also
        logs the series' styles)."""
        rec = self.rec
        if self._scene is not None:
            animate_robot(rec, self._scene, span.recording, span.display, span.window)
        log_joint_signals(rec, span, {limb.name: limb.joints for limb in setup.limbs},
                          style=first)
        log_imu(rec, span, style=first)
        log_true_contacts(rec, span, style=first)

    def log_inputs(self, setup: Setup, inputs: Conditioned) -> None:
        """The robot and its recorded motion, raw and filtered joint signals of the limbs to be
        analyzed, IMU signals, true contact forces, the hold-out marker (a whole log)."""
        self._span = Span.whole(inputs.recording, inputs.signals, self.full_rate)
        self.log_robot(setup, inputs.recording)
        sig = inputs.signals
        n_id = setup.n_identification
        log_holdout_marker(self.rec, float(sig.t_s[0]),
                           float(sig.t_s[n_id]) if n_id < sig.t_s.shape[0] else None)
        self.log_span(setup, self._span, first=True)
        self.rec.flush()  # encode and write the bulk now, not after the results

    def log_limb(
        self,
        limb: LimbAnalysis,
        setup: Setup,
        inputs: Conditioned,
        predictions: LimbPredictions | None = None,
    ) -> None:
        """One limb's measured vs predicted torques and residuals, parameters and condition
        numbers (``predictions`` from :func:`legid.predictions.predict_limb` when None)."""
        name = limb.limb.name
        span = self._span or Span.whole(inputs.recording, inputs.signals, self.full_rate)
        log_torques(self.rec, {name: predictions or predict_limb(setup, inputs, limb)},
                    rows=span.signal_rows())
        log_limb_parameters(self.rec, name, limb)
        self._limbs_logged.add(name)

    def log_results(
        self,
        analysis: Analysis,
        predictions: Mapping[str, LimbPredictions] | None,
        contact_forces: Mapping[str, FootForces],
    ) -> None:
        """Every limb not yet logged with :meth:`log_limb`, the estimated contact forces and the
        Markdown summary (a whole log)."""
        inputs = analysis.whole("the .rrd")
        for name, limb in analysis.limbs.items():
            if name not in self._limbs_logged:
                self.log_limb(limb, analysis.setup, inputs,
                              predictions[name] if predictions else None)
        log_estimated_contacts(self.rec, contact_forces,
                               Display(int(inputs.recording.joints.t_ns[0]), self.full_rate))
        self.log_summary(analysis)

    def log_summary(self, analysis: Analysis) -> None:
        """The Markdown summary (with the robot's warnings) and the blueprint (its torque views
        need every limb's prediction series)."""
        log_summary(self.rec, analysis, self._robot_warnings)
        self.rec.send_blueprint(default_blueprint(
            analysis.setup, robot=self._scene.view if self._scene is not None else None,
            series={name: list(limb.prediction_parameters())
                    for name, limb in analysis.limbs.items()}))

    def commit(self) -> None:
        """Flush, close and move the file to its target: without ``force`` by a link that
        fails if the target appeared meanwhile (another run's output is never replaced).

        Raises:
            OutputError: the target appeared while this file was written (without ``force``).
        """
        self.rec.flush()
        self.rec.disconnect()
        self._out.commit()

    def discard(self) -> None:
        """Close and delete the temporary file (the target is left as it was)."""
        with contextlib.suppress(Exception):
            self.rec.disconnect()
        self._out.discard()


def write_rrd(
    analysis: Analysis,
    path: str | os.PathLike[str],
    *,
    force: bool = False,
    predictions: Mapping[str, LimbPredictions] | None = None,
    contact_forces: Mapping[str, FootForces] | None = None,
    mesh_paths: Sequence[str | os.PathLike[str]] = (),
    full_rate: bool = False,
) -> None:
    """Write the analysis as a Rerun recording, opened with ``rerun PATH``.

    Args:
        analysis: what :func:`legid.analyze` returned. A log analyzed block by block
            (``stream``) is read again block by block (:mod:`legid.diagnostics.streamed`):
            memory does not grow with the log, and the content is the whole log's.
        path: the ``.rrd`` to create (through a temporary file in the same folder and a rename).
        force: replace an existing file.
        predictions: torques from :func:`legid.predictions.predict_torques`, to share them with
            the static report (computed here when None).
        contact_forces: foot contact forces estimated from the identified dynamics
            (:func:`legid.contact_forces.estimate_contact_forces`), logged beside the truth.
        mesh_paths: folders the robot's meshes may be read from besides the ``urdf`` file's
            own package (a URDF from the log gets meshes from these only).
        full_rate: every sample of the long series (default: decimated for display).
    Raises:
        UsageError: ``path`` exists and ``force`` is False, or the folder is not writable.
    """
    if analysis.streamed:
        from legid.diagnostics.streamed import write_streamed

        write_streamed(analysis, RrdSession(path, force=force, mesh_paths=mesh_paths,
                                            full_rate=full_rate))
        return
    inputs = analysis.whole("the .rrd")
    session = RrdSession(path, force=force, mesh_paths=mesh_paths, full_rate=full_rate)
    try:
        session.log_inputs(analysis.setup, inputs)
        session.log_results(analysis, predictions, contact_forces or {})
        session.commit()
    finally:
        session.discard()


__all__ = [
    "APPLICATION_ID",
    "RrdSession",
    "check_rrd_target",
    "default_rrd_path",
    "write_rrd",
]
