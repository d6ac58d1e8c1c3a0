"""``write_rrd``: every part of the ``.rrd``, written atomically."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import rerun as rr

from legid.diagnostics.blueprint import default_blueprint
from legid.diagnostics.charts import log_parameters, log_summary
from legid.diagnostics.robot import log_robot
from legid.diagnostics.series import (
    log_contacts,
    log_holdout_marker,
    log_imu,
    log_joint_signals,
    log_torques,
)
from legid.errors import UsageError
from legid.pipeline import Analysis

if TYPE_CHECKING:
    from legid.contact_forces import FootForces
from legid.predictions import LimbPredictions, predict_torques

APPLICATION_ID = "legid"


def default_rrd_path(
    log: str | os.PathLike[str], json_out: str | os.PathLike[str] | None = None
) -> Path:
    """Where ``--rrd`` writes by default: beside the JSON output (``OUT.json`` -> ``OUT.rrd``),
    else ``<log name>.rrd`` in the current folder."""
    if json_out is not None:
        return Path(json_out).with_suffix(".rrd")
    return Path(Path(log).name).with_suffix(".rrd")


def write_rrd(
    analysis: Analysis,
    path: str | os.PathLike[str],
    *,
    force: bool = False,
    predictions: Mapping[str, LimbPredictions] | None = None,
    contact_forces: Mapping[str, FootForces] | None = None,
) -> None:
    """Write the analysis as a Rerun recording, opened with ``rerun PATH``.

    Args:
        analysis: what :func:`legid.pipeline.analyze` returned.
        path: the ``.rrd`` to create (through a temporary file in the same folder and a rename).
        force: replace an existing file.
        predictions: torques from :func:`legid.predictions.predict_torques`, to share them with
            the static report (computed here when None).
        contact_forces: foot contact forces estimated from the identified dynamics
            (:func:`legid.contact_forces.estimate_contact_forces`), logged beside the truth.
    Raises:
        UsageError: ``path`` exists and ``force`` is False, or the folder is not writable.
    """
    target = Path(path)
    if target.exists() and not force:
        raise UsageError(f"{target} exists: choose another --rrd path or pass --force")
    if target.is_dir():
        raise UsageError(f"{target} is a folder: give the path of a .rrd file")
    predicted = predict_torques(analysis) if predictions is None else predictions
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                                        dir=target.parent)
    except OSError as err:
        raise UsageError(f"cannot write {target}: {err.strerror}; choose a writable --rrd path"
                         ) from err
    os.close(fd)
    try:
        _write(analysis, predicted, tmp_name, contact_forces or {})
        os.chmod(tmp_name, 0o644)  # mkstemp creates 0600; an .rrd is meant to be shared
        os.replace(tmp_name, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)


def _write(
    analysis: Analysis,
    predictions: Mapping[str, LimbPredictions],
    file: str,
    contact_forces: Mapping[str, FootForces],
) -> None:
    rec = rr.RecordingStream(APPLICATION_ID, send_properties=False)
    try:
        rec.save(file)
        rec.send_recording_name(Path(analysis.source).name)
        frame, warnings = log_robot(rec, analysis.recording, analysis.options.urdf)
        rec.send_blueprint(default_blueprint(analysis, has_robot=frame is not None))
        log_summary(rec, analysis, warnings)
        log_parameters(rec, analysis)
        log_holdout_marker(rec, analysis)
        log_torques(rec, predictions)
        log_joint_signals(rec, analysis)
        log_imu(rec, analysis)
        log_contacts(rec, analysis, contact_forces)
        rec.flush()
    finally:
        rec.disconnect()
