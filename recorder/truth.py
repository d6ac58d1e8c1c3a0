"""The simulator's true parameters, as the ``legid.truth`` metadata record.

Inertial parameters come from :meth:`legid.model.RobotModel.standard_parameters` (pinocchio's
``toDynamicParameters`` of each movable joint's lumped body, about the joint frame), so that
parameter naming exists once in the project; the joint terms are the friction the recorder
applied (the URDF's own ``damping``/``friction`` are not used by the simulation).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from legid import schema
from legid.model import RobotModel


def true_parameters(
    model: RobotModel,
    joint_names: Sequence[str],
    *,
    fv: NDArray[np.float64],
    fc: NDArray[np.float64],
    fo: NDArray[np.float64],
) -> dict[str, float]:
    """Name -> true value (SI) of every standard parameter and joint term.

    Args:
        model: the robot model of the simulated URDF.
        joint_names: J joints, the order of ``fv``, ``fc``, ``fo``.
        fv: (J,) viscous [N·m·s/rad]; fc: (J,) Coulomb [N·m]; fo: (J,) offset [N·m] friction.
    """
    values = model.standard_parameters()
    for j, joint in enumerate(joint_names):
        values[schema.joint_parameter_name(joint, "fv")] = float(fv[j])
        values[schema.joint_parameter_name(joint, "fc")] = float(fc[j])
        values[schema.joint_parameter_name(joint, "fo")] = float(fo[j])
        values[schema.joint_parameter_name(joint, "ia")] = 0.0  # no rotor inertia simulated
    return values


def truth_record(parameters: Mapping[str, float],
                 accel_bias: NDArray[np.float64] | None = None) -> dict[str, str]:
    """The ``legid.truth`` metadata record (string values); ``accel_bias`` (3,) the
    accelerometer's constant bias drawn [m/s², IMU axes], when the sensors have one."""
    record = {
        schema.TRUTH_PARAMETERS: json.dumps(dict(parameters), sort_keys=True),
        schema.TRUTH_FRAME: "joint",
    }
    if accel_bias is not None:
        record[schema.TRUTH_ACCEL_BIAS] = json.dumps([float(v) for v in accel_bias])
    return record
