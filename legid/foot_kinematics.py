"""Position and translational Jacobian of a point of a limb's foot, in the base frame (the
contact-force estimate and the recorder's foot placement use them)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from legid.errors import SignalError

if TYPE_CHECKING:
    from legid.regressors import LimbRegressor

FloatArray = NDArray[np.float64]


def _points(limb: str, n: int, point: ArrayLike) -> FloatArray:
    """(N, 3) points from a (3,) or (N, 3) array."""
    p = np.asarray(point, dtype=np.float64)
    if p.shape == (3,):
        return np.broadcast_to(p, (n, 3))
    if p.shape == (n, 3):
        return p
    raise SignalError(f"limb {limb}: expected a foot point of shape (3,) or ({n}, 3), "
                      f"found {p.shape}")


def foot_kinematics(
    regressor: LimbRegressor,
    q: ArrayLike,
    point: ArrayLike = (0.0, 0.0, 0.0),
    *,
    offset_in_base: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Position and translational Jacobian of a point of the foot, in the base frame.

    The point is ``R_foot · point + offset_in_base`` from the foot frame origin: e.g. for a
    spherical foot of centre c and radius r, ``point = c`` and ``offset_in_base = −r·up``
    (up in the base frame) give the contact point. The Jacobian is that of the foot's
    material point there (the one the ground force acts on), with the base at rest.

    Args:
        regressor: the limb's regressor (its reduced model and joint order).
        q: (N, n) joint positions [rad], the limb's joint order.
        point: (3,) or (N, 3) in the foot link's frame [m]; default the frame origin.
        offset_in_base: (3,) or (N, 3) added in the base frame [m]; default none.
    Returns:
        position (N, 3) [m] and Jacobian (N, 3, n) [m/rad] with ṗ = J q̇, in the base frame.
    """
    q_ = regressor.check_samples("q", q)
    n, limb = q_.shape[0], regressor.limb.name
    points = _points(limb, n, point)
    offsets = _points(limb, n, (0.0, 0.0, 0.0) if offset_in_base is None else offset_in_base)
    model = regressor.reduced_model
    data = model.createData()
    frame = regressor.model.body_frame(model, regressor.limb.foot)
    qp = regressor.configurations(q_)
    position = np.empty((n, 3))
    jacobian = np.empty((n, 3, regressor.n_joints))
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for i in range(n):
        full = pin.computeFrameJacobian(model, data, qp[i], frame, world)
        full = full[:, regressor.velocity_indices]
        placement = data.oMf[frame]
        offset = placement.rotation @ points[i] + offsets[i]
        position[i] = placement.translation + offset
        # v_point = v_origin + ω × r = J_lin q̇ − [r]× J_ang q̇.
        x, y, z = offset
        skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        jacobian[i] = full[:3] - skew @ full[3:]
    return position, jacobian
