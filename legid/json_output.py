"""The JSON document of an analysis (``legid-analyze --json``).

The layout is documented in ``docs/json-output.md``; bump :data:`SCHEMA_VERSION` on any change
that is not an addition.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from legid import __version__
from legid.analysis import Analysis, LimbAnalysis
from legid.outputs import write_text

if TYPE_CHECKING:
    from legid.contact_forces import FootForces
    from legid.options import MethodName
    from legid.validation import Validation

SCHEMA_VERSION = 2


def to_document(
    analysis: Analysis, *, contact_forces: Mapping[str, FootForces] | None = None,
    validation: Mapping[str, Mapping[MethodName, Validation]] | None = None,
) -> dict[str, Any]:
    """The JSON-ready document of an analysis (see ``docs/json-output.md``), with the foot
    contact-force errors of :func:`legid.contact_forces.estimate_contact_forces` and the
    ``params`` validation of :func:`legid.validation.validate` if given (the latter as
    ``limbs.<limb>.validation.<method>``)."""
    setup = analysis.setup
    log = setup.log
    meta = dict(log.metadata)
    options = analysis.options
    n = analysis.n_samples
    return {
        "schema_version": SCHEMA_VERSION,
        "legid_version": __version__,
        "source": Path(analysis.source).name,
        "recording": {
            "robot": meta.get("robot"),
            "scenario": meta.get("scenario"),
            "sensor_profile": meta.get("sensor_profile"),
            "seed": meta.get("seed"),
            "joints": list(log.joint_names),
            "has_imu": log.has_imu,
            "has_truth": log.truth is not None,
        },
        "options": {
            "methods": list(options.methods),
            "filter": options.filter,
            "holdout": options.holdout,
            "rotation": options.rotation,
            # as used: False for a log without IMU; a still body uses the IMU's mean
            "use_imu": setup.motion.from_imu or setup.motion.still,
            "friction": list(options.friction.terms),
            "friction_offset": "chosen per limb" if options.friction.choose_offset else "fixed",
            "window_s": options.window_s,
            "min_speed": options.min_speed,
            "velocity": options.velocity,
            "encoder_resolution": options.encoder_resolution,
            "imu_bias_std": list(options.imu_bias_std) if options.imu_bias_std else None,
            "filter_cutoff_hz": dict(options.filter_cutoff_hz or {}) or None,
            "still_body": setup.motion.still,  # as used (the option's "auto" decided)
            "accel_bias": options.accel_bias,  # the choice per limb: limbs.*.accelerometer_bias
            "prior_urdf": (None if options.prior_urdf is None
                           else Path(options.prior_urdf).name),
        },
        "filters": {
            "joints": setup.settings.to_dict(),
            "imu": None if setup.imu_settings is None else setup.imu_settings.to_dict(),
            "per_joint": {name: f.to_dict() for name, f in zip(
                setup.joint_names, setup.joint_settings, strict=True)}
            if setup.joint_settings else None,
        },
        "signals": {
            "n_samples": int(n),
            "n_identification": int(analysis.n_identification),
            "n_holdout": int(n - analysis.n_identification),
            "duration_s": float(analysis.duration_s),
            "encoder_step_rad": setup.encoder_step,
            "streamed_blocks_of": setup.block_samples,
        },
        "limbs": _limbs_document(analysis, validation or {}),
        **({"contact_forces": {foot: f.summary() for foot, f in contact_forces.items()}}
           if contact_forces else {}),
        "warnings": list(analysis.warnings),
    }


def _limbs_document(analysis: Analysis, validation: Mapping[str, Mapping[MethodName, Validation]]
                    ) -> dict[str, Any]:
    limbs = {name: _limb_document(limb) for name, limb in analysis.limbs.items()}
    for name, methods in validation.items():
        limbs.setdefault(name, {})["validation"] = {m: v.to_dict() for m, v in methods.items()}
    return limbs


def _floats(values: NDArray[np.float64] | Sequence[float] | None) -> list[float | None] | None:
    if values is None:
        return None
    return [None if not math.isfinite(float(v)) else float(v) for v in np.asarray(values).ravel()]


def _limb_document(limb: LimbAnalysis) -> dict[str, Any]:
    base = limb.base
    expressions = base.expressions()
    truth = limb.true_values
    parameters = [
        {
            "name": base.names[i],
            "expression": expressions[i],
            "link": int(base.link[i]),
            "leading": base.standard_names[int(base.independent[i])],
            "true": None if truth is None else float(truth[i]),
        }
        for i in range(len(base.names))
    ]
    methods: dict[str, Any] = {}
    for name, outcome in limb.methods.items():
        result = outcome.result
        entry: dict[str, Any] = {
            "estimates": _floats(result.estimates),
            "std_errors": _floats(result.std_errors),
            "condition_numbers": _floats(result.condition_numbers),
            "residual_rms": _floats(result.residual_rms),
            "holdout_rms": _floats(outcome.holdout_rms),
            "identifiable": [bool(x) for x in np.asarray(result.identifiable)],
            "warnings": list(result.warnings),
        }
        if truth is not None:
            error = np.asarray(result.estimates) - truth
            entry["abs_error"] = _floats(error)
        if outcome.holdout_rms is not None and limb.torque_rms is not None:
            entry["holdout_relative"] = _floats(outcome.holdout_rms / limb.torque_rms)
        if outcome.holdout_rms_all is not None and limb.torque_rms_all is not None:
            entry["holdout_rms_all"] = _floats(outcome.holdout_rms_all)
            entry["holdout_relative_all"] = _floats(outcome.holdout_rms_all
                                                    / limb.torque_rms_all)
        if result.standard is not None:
            entry["standard_parameters"] = result.standard.to_dict()
        methods[name] = entry
    return {
        "joints": list(limb.limb.joints),
        "links": list(limb.limb.links),
        "friction": list(limb.dynamics.regressor.friction.terms),
        "friction_offset": None if limb.friction_offset is None else dict(limb.friction_offset),
        "base_parameters": parameters,
        "unidentifiable": list(base.unidentifiable),
        "torque_rms_holdout": _floats(limb.torque_rms),
        "torque_rms_holdout_all": _floats(limb.torque_rms_all),
        "torque_noise_floor": _floats(limb.torque_noise_floor),
        "samples_used": _floats(limb.joint_moving_fraction),
        # what was done with the accelerometer's constant bias, per row form (not a base
        # parameter: it belongs to this log's IMU)
        "accelerometer_bias": {form: b.to_dict() for form, b in limb.accel_bias.items()},
        "methods": methods,
    }


def write_json(document: dict[str, Any], path: str | os.PathLike[str], *, force: bool) -> None:
    """Write ``document`` to ``path`` atomically; refuse an existing file unless ``force``.

    Raises:
        OutputError: the target exists (without ``force``) or cannot be written.
    """
    write_text(json.dumps(document, indent=2) + "\n", path, force=force)


__all__ = ["SCHEMA_VERSION", "to_document", "write_json"]
