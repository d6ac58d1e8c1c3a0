"""Validation on a separate log (``legid-analyze VALID.mcap --params IDENT.json``).

Every identification paper validates on a trajectory the parameters were not fitted on. Each
limb of the ``--params`` file whose joints this log has is predicted on every sample of this
log, with each method's parameters (``legid.parameter_files``: the base parameters on their
leading standard parameters), and compared with the *measured* torque (the log's efforts on the
analysis clock, not the filtered ones: the literature's validation RMS includes the sensor's
noise). Per joint: the torque RMS, the error RMS over every sample, and over the samples an
identification of this log would use (``legid.sample_selection``, relaxed as identification
relaxes it). The overall relative error is √(Σ_j error_j²) / √(Σ_j torque_j²) over every sample.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid.analysis import Analysis
from legid.errors import IdentificationError
from legid.friction import FrictionModel
from legid.limb_dynamics import LimbDynamics, MotionPolicy
from legid.options import METHOD_NAMES, MethodName
from legid.parameter_files import LimbParameters, load_parameters, methods_in
from legid.regressors import LimbRegressor
from legid.sample_selection import SELECTION_LEVELS, relaxed_levels, usable_samples
from legid.schema import JOINT_PARAMETER_SUFFIXES
from legid.signals import resample

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Validation:
    """One method's prediction of one limb's torques on the validation log.

    Attributes:
        joints: the limb's joints.
        torque_rms: (n,) RMS of the measured torque over every sample [N·m].
        error_rms: (n,) RMS of measured − predicted torque over every sample [N·m].
        error_rms_moving: (n,) the same over the samples identification would use for each
            joint (its own moving samples, ``legid.sample_selection``) [N·m].
        torque_rms_moving: (n,) the measured torque's RMS over those samples [N·m].
        n_samples: samples of the log; n_moving: of them, those identification would use for
            some joint.
    """

    joints: tuple[str, ...]
    torque_rms: FloatArray
    error_rms: FloatArray
    error_rms_moving: FloatArray
    torque_rms_moving: FloatArray
    n_samples: int
    n_moving: int

    @property
    def relative(self) -> float:
        """Overall relative error over every sample: √Σ error² / √Σ torque²."""
        return float(np.sqrt(np.sum(self.error_rms**2) / np.sum(self.torque_rms**2)))

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (``limbs.<limb>.validation.<method>``)."""
        return {
            "joints": list(self.joints),
            "torque_rms": [float(x) for x in self.torque_rms],
            "error_rms": [float(x) for x in self.error_rms],
            "error_rms_moving": [float(x) for x in self.error_rms_moving],
            "torque_rms_moving": [float(x) for x in self.torque_rms_moving],
            "relative": self.relative,
            "n_samples": self.n_samples,
            "n_moving": self.n_moving,
        }


def _friction_of(parameters: LimbParameters) -> FrictionModel:
    """The friction model the file's leading parameters were identified with."""
    terms = {lead.rsplit(".", 1)[-1] for lead in parameters.leading}
    return FrictionModel.from_terms(t for t in JOINT_PARAMETER_SUFFIXES if t in terms)


def _measured(analysis: Analysis) -> FloatArray:
    """(N, J) the log's measured torques on the analysis clock [N·m] (the filtered ones when
    the log has only commanded torques)."""
    inputs = analysis.whole("`params` validation")
    joints, signals = inputs.recording.joints, inputs.signals
    if joints.effort is None:
        return signals.tau
    columns = [joints.names.index(n) for n in signals.joint_names]
    effort = np.asarray(joints.effort, dtype=np.float64)[:, columns]
    return np.asarray(resample(np.asarray(joints.t_ns), effort, signals.t_ns), np.float64)


def validate(analysis: Analysis, params: str | os.PathLike[str]
             ) -> dict[str, dict[MethodName, Validation]]:
    """Limb -> method -> :class:`Validation` of the ``params`` file's parameters on the log
    ``analysis`` read (a whole log).

    Raises:
        OptionError: ``params`` is not a legid-analyze document (option ``params``).
        IdentificationError: no limb of the file is in this log's robot, or a limb's
            parameters belong to another robot or friction model.
    """
    inputs = analysis.whole("`params` validation")
    signals = inputs.signals
    model = analysis.model
    options = analysis.options
    methods = [m for m in METHOD_NAMES if m in methods_in(params)]
    files = {m: load_parameters(params, method=m) for m in methods}
    limbs = {limb.name: limb for limb in model.limbs}
    names = [name for name in (files[methods[0]] if methods else {}) if name in limbs]
    if not names:
        raise IdentificationError(
            f"{params}: none of its limbs is a limb of this log's robot "
            f"({', '.join(limbs) or 'none'}); validate on a log of the same robot")
    motion = MotionPolicy.of(use_imu=options.use_imu, has_imu=signals.omega is not None,
                             imu_rotation_in_base=model.imu_rotation_in_base)
    measured = _measured(analysis)
    out: dict[str, dict[MethodName, Validation]] = {}
    for name in names:
        regressor = LimbRegressor(model, name, friction=_friction_of(files[methods[0]][name]),
                                  rotation=options.rotation)
        dynamics = LimbDynamics(regressor, motion, signals.joint_names)
        masks = {level: usable_samples(signals, dynamics.columns, limb=name, options=options,
                                       rate_hz=signals.rate_hz, level=level)
                 for level in SELECTION_LEVELS}
        n = signals.t_s.shape[0]
        levels = relaxed_levels({k: m.sum(axis=0) for k, m in masks.items()}, n)
        usable = np.stack([masks[lv][:, s] for s, lv in enumerate(levels)], axis=1)
        tau = measured[:, list(dynamics.columns)]
        out[name] = {}
        for method in methods:
            standard = files[method][name].standard_vector(regressor.parameter_names)
            error = tau - dynamics.predict_standard(signals, standard)
            moving = np.maximum(1, usable.sum(axis=0))
            out[name][method] = Validation(
                joints=tuple(limbs[name].joints),
                torque_rms=np.sqrt(np.mean(tau**2, axis=0)),
                error_rms=np.sqrt(np.mean(error**2, axis=0)),
                error_rms_moving=np.sqrt(np.sum(np.where(usable, error, 0.0) ** 2, axis=0)
                                         / moving),
                torque_rms_moving=np.sqrt(np.sum(np.where(usable, tau, 0.0) ** 2, axis=0)
                                          / moving),
                n_samples=n, n_moving=int(usable.any(axis=1).sum()),
            )
    return out


def format_validation(validation: dict[str, dict[MethodName, Validation]]) -> list[str]:
    """Terminal lines: per limb and joint, the torque RMS and each method's error RMS (every
    sample; the samples identification would use), with the overall relative error."""
    lines: list[str] = []
    for limb, methods in validation.items():
        first = next(iter(methods.values()))
        lines.append(f"validation of limb {limb} on this log ({first.n_samples} samples, "
                     f"{first.n_moving} moving) [N·m] (% of the joint's torque RMS), every "
                     "sample / moving samples:")
        for j, joint in enumerate(first.joints):
            row = f"  {joint:15} torque RMS {first.torque_rms[j]:8.3f}"
            for method, v in methods.items():
                pct = 100 * v.error_rms[j] / v.torque_rms[j] if v.torque_rms[j] > 0 else np.nan
                pct_m = (100 * v.error_rms_moving[j] / v.torque_rms_moving[j]
                         if v.torque_rms_moving[j] > 0 else np.nan)
                row += f"  {method} {v.error_rms[j]:.4f} ({pct:.2f}% / {pct_m:.2f}%)"
            lines.append(row)
        lines.append("  overall relative error (every sample): " + ", ".join(
            f"{method} {100 * v.relative:.2f}%" for method, v in methods.items()))
    return lines


__all__ = ["Validation", "format_validation", "validate"]
