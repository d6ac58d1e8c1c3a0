"""Whether a limb's torques carry a constant offset: ``fo`` of the friction model, from the data.

A joint-torque sensor's offset (a zero that drifted, a cable's preload) is common on real robots
and absent from a simulator's logs; identifying ``fo`` on every log would add a base parameter
per joint that a simulated log does not need (paper16's Table I has none). So, by default, each
limb gets ``fo`` when its data show an offset: on the structure sample (the thinned moving
samples the base parameters are found from, ``legid.sampling``), the limb's torque equations are
fitted by least squares with and without the offset columns (each joint's rows where it moves,
rows weighted by each joint's residual σ, every solve in the standard parameters: the residual
does not depend on the parameterization). Both fits also carry the three directions of a bias
of the specific force (an accelerometer's residual bias, a base out of level), linearized about
the fit without them: that error is nearly constant over a limb's range of motion, and without
them a realistic-uncalibrated paper16 hang's IMU bias looked like an offset (shares 34–40 %,
now ≤ 0.5 %). The offset is taken when it explains at least
:data:`OFFSET_SHARE` of some joint's residual variance *and* its fitted offset is at least
:data:`OFFSET_OF_TORQUE` of that joint's torque RMS. The first condition rejects offsets within
the residual's own spread, the second the small constants an exact (noise-free) log's tiny
residual can contain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.friction import FrictionModel
from legid.identification.factors import triangular
from legid.regressors import BaseMotion, LimbRegressor
from legid.sampling import StructureValues

FloatArray = NDArray[np.float64]

#: Share of a joint's residual variance (without ``fo``) the offset must explain. Measured
#: (``docs/results.md`` §7): realistic 20 s hangs of paper16, go1 and Go2-W (seeds 1, 2) and a
#: realistic shake at most 0.054, the shipped ideal log 0.001; the real Panda 0.93 (whole run),
#: 0.87 (first three quarters), 0.55 (its 5 s last quarter alone).
OFFSET_SHARE = 0.2
#: The fitted offset's size, as a share of the joint's torque RMS, it must reach as well.
OFFSET_OF_TORQUE = 0.005
#: Fewest structure samples the test runs on (fewer: no offset).
MIN_OFFSET_SAMPLES = 100
#: Least squares' relative rank tolerance on the singular values.
_RCOND = 1e-10


@dataclass(frozen=True)
class OffsetTest:
    """The offset test of one limb.

    Attributes:
        joints: (n,) the limb's joints.
        share: (n,) the share of each joint's residual variance the offset explains.
        offset: (n,) the fitted offsets [N·m].
        torque_rms: (n,) each joint's torque RMS on its rows [N·m].
        included: whether ``fo`` is added to the limb's friction model.
    """

    joints: tuple[str, ...]
    share: FloatArray
    offset: FloatArray
    torque_rms: FloatArray
    included: bool

    def to_dict(self) -> dict[str, object]:
        """The JSON's ``limbs.<limb>.friction_offset``."""
        return {"included": self.included, "share_threshold": OFFSET_SHARE,
                "offset_threshold_of_torque_rms": OFFSET_OF_TORQUE,
                "joints": {j: {"residual_share": float(s), "offset": float(o),
                               "torque_rms": float(t)}
                           for j, s, o, t in zip(self.joints, self.share, self.offset,
                                                 self.torque_rms, strict=True)}}

    def describe(self, limb: str) -> str:
        """One line for the terminal: what was chosen and why."""
        best = int(np.argmax(self.share))
        verdict = "added" if self.included else "not added"
        return (f"friction offset fo {verdict} on limb {limb}: it explains up to "
                f"{100 * self.share[best]:.1f} % of a joint's residual variance "
                f"({self.joints[best]}, offset {self.offset[best]:.3g} N·m; "
                f"thresholds {100 * OFFSET_SHARE:.0f} % and {100 * OFFSET_OF_TORQUE:.1f} % "
                "of the torque RMS)")


def _joint_factors(W: FloatArray, tau: FloatArray, used: NDArray[np.bool_]) -> FloatArray:
    """(n, c + 1, c + 1) each joint's triangular factor of ``[W_s | τ_s]`` on its used rows
    (``W`` (K, n, c), ``tau`` (K, n)): ``||W_s x − τ_s||² = ||R_s [x; −1]||²`` for every x, and
    for every subset of the columns (x zero off it), so that each fit below is a small problem.
    """
    n, c = tau.shape[1], W.shape[-1]
    out = np.zeros((n, c + 1, c + 1))
    for s in range(n):
        rows = np.concatenate([W[used[:, s], s], tau[used[:, s], s, None]], axis=1)
        if rows.shape[0]:
            out[s] = triangular(rows)
    return out


def _joint_rss(R: FloatArray, columns: list[int], x: FloatArray) -> FloatArray:
    """(n,) each joint's residual sum of squares at ``x`` (on ``columns``) from its factor."""
    residual = R[:, :, columns] @ x - R[:, :, -1]
    return np.asarray(np.sum(residual**2, axis=1))


def _fit(R: FloatArray, columns: list[int], rows: NDArray[np.int64]) -> FloatArray:
    """Two-step weighted least squares on ``columns`` of the joints' factors ``R``
    (:func:`_joint_factors`; ``rows`` (n,) their used rows): each joint's rows weighted by
    the inverse of its residual σ of the step before."""
    weights: FloatArray = np.ones(R.shape[0])
    x = np.zeros(len(columns))
    for _ in range(2):
        A = (R[:, :, columns] * weights[:, None, None]).reshape(-1, len(columns))
        b = (R[:, :, -1] * weights[:, None]).reshape(-1)
        x = np.asarray(np.linalg.lstsq(A, b, rcond=_RCOND)[0], dtype=np.float64)
        sigma = np.sqrt(_joint_rss(R, columns, x) / rows)
        top = float(np.max(sigma))
        if top <= 0.0:
            break
        weights = 1.0 / np.maximum(sigma, 1e-12 * top)
    return x


def _padded(x: FloatArray, columns: list[int], p: int) -> FloatArray:
    """(p,) with ``x`` at ``columns``, 0 elsewhere."""
    out = np.zeros(p)
    out[columns] = x
    return out


def offset_test(regressor: LimbRegressor, values: StructureValues, *, body_rotates: bool
                ) -> OffsetTest:
    """The offset test of ``regressor``'s limb on its structure sample ``values``.

    ``regressor``'s friction model is extended with ``fo`` for the fit; ``body_rotates`` as for
    the base parameters (without it the body's rotation is left out of the rows).
    """
    with_fo = LimbRegressor(regressor.model, regressor.limb.name,
                            friction=regressor.friction.with_offset(),
                            rotation=regressor.rotation)
    motion = values.motion
    if not body_rotates:
        zeros = np.zeros_like(motion.angular_velocity)
        motion = BaseMotion(zeros, zeros, motion.specific_force)
    W = with_fo.inverse_dynamics(values.q, values.dq, values.ddq, motion)
    names = with_fo.parameter_names
    fo_cols = [names.index(f"{joint}.fo") for joint in with_fo.limb.joints]
    others = [c for c in range(len(names)) if c not in set(fo_cols)]
    used, tau = values.used, values.tau
    rows = np.maximum(used.sum(axis=0), 1)
    # A bias of the specific force (the accelerometer's, or a base mounted out of level) is the
    # other constant-like error of a limb's torques: both fits carry its three directions,
    # linearized about the fit without them, so that fo answers only what they do not.
    first = _fit(_joint_factors(W[:, :, others], tau, used), list(range(len(others))), rows)
    tilt = with_fo.specific_force_rows(values.q, np.eye(3)) @ _padded(first, others, W.shape[-1])
    W = np.concatenate([W, np.moveaxis(tilt, 0, -1)], axis=-1)
    keep = [*others, *range(len(names), len(names) + 3)]
    every = list(range(W.shape[-1]))
    R = _joint_factors(W, tau, used)
    x1 = _fit(R, every, rows)
    x0 = _padded(_fit(R, keep, rows), keep, W.shape[-1])
    rss1, rss0 = _joint_rss(R, every, x1), _joint_rss(R, every, x0)
    share = np.where(rss0 > 0, (rss0 - rss1) / np.where(rss0 > 0, rss0, 1.0), 0.0)
    torque_rms = np.sqrt(np.sum(np.where(used, tau, 0.0) ** 2, axis=0) / rows)
    offset = x1[fo_cols]
    shown = (share >= OFFSET_SHARE) & (np.abs(offset) >= OFFSET_OF_TORQUE * torque_rms)
    return OffsetTest(joints=tuple(with_fo.limb.joints), share=np.asarray(share),
                      offset=np.asarray(offset), torque_rms=np.asarray(torque_rms),
                      included=bool(np.any(shown)))


def chosen_friction(friction: FrictionModel, test: OffsetTest | None) -> FrictionModel:
    """The limb's friction model: ``friction`` with ``fo`` when its test included it."""
    if test is not None and test.included:
        return friction.with_offset()
    return friction.fixed()


__all__ = ["MIN_OFFSET_SAMPLES", "OFFSET_OF_TORQUE", "OFFSET_SHARE", "OffsetTest",
           "chosen_friction", "offset_test"]
