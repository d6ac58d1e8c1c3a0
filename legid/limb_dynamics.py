"""A limb's equations on the analysis's signals: :class:`LimbDynamics`.

It carries what every user of a limb's model needs, so that none rebuilds it from options: the
limb's regressor (friction terms, rotation), the policy that turns the conditioned IMU signals
into the body's motion (:class:`MotionPolicy`), the column order of the conditioned joint
arrays and, once found, the limb's base parameters. Its :meth:`LimbDynamics.predict` is the one
"torque on every sample" path: held-out validation, the ``.rrd``, the report and the contact
forces use it.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.base_parameters import BaseParameters, compute_base_parameters
from legid.errors import IdentificationError
from legid.identification import predict
from legid.model import Limb
from legid.options import CHUNK_SAMPLES
from legid.regressors import BaseMotion, LimbRegressor
from legid.sampling import StructureValues
from legid.schema import STANDARD_GRAVITY
from legid.signals import ConditionedSignals

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Rows = slice | IntArray


@dataclass(frozen=True)
class MotionPolicy:
    """How the body's motion enters the limb equations.

    Attributes:
        from_imu: take ω, ω̇ and the specific force from the conditioned IMU signals; False:
            the body is at rest and upright (no IMU, or the IMU is not used).
        up_in_imu: (3,) the specific force of a body at rest [m/s²] in the IMU axes (+g along
            the base's z), used when ``from_imu`` is False.
        still: ``up_in_imu`` is the IMU's whole-log mean of a still body (``legid.still_body``),
            not the upright default.
    """

    from_imu: bool
    up_in_imu: FloatArray
    still: bool = False

    @classmethod
    def of(cls, *, use_imu: bool, has_imu: bool, imu_rotation_in_base: FloatArray
           ) -> MotionPolicy:
        """The IMU when it is used and the log has one, else a body at rest and upright."""
        up = imu_rotation_in_base.T @ np.array([0.0, 0.0, STANDARD_GRAVITY])
        return cls(from_imu=use_imu and has_imu, up_in_imu=np.asarray(up, dtype=np.float64))

    def motion(self, signals: ConditionedSignals, rows: Rows) -> BaseMotion:
        """The body's motion at ``rows`` of ``signals``."""
        if not self.from_imu:
            return BaseMotion.fixed(signals.t_s[rows].shape[0], specific_force=self.up_in_imu)
        if signals.omega is None or signals.omega_dot is None or signals.specific_force is None:
            raise IdentificationError(
                "the motion policy takes the body's motion from the IMU, but these signals "
                "have no IMU; analyze with use_imu=False"
            )
        return BaseMotion(
            angular_velocity=signals.omega[rows],
            angular_acceleration=signals.omega_dot[rows],
            specific_force=signals.specific_force[rows],
        )


class RowCache:
    """Base-regressor rows (N, n, n_b) of the samples already evaluated, kept while one limb of a
    whole log is analyzed so that its every-sample predictions reuse them."""

    def __init__(self, n_samples: int, n_joints: int, n_base: int) -> None:
        self.rows = np.empty((n_samples, n_joints, n_base))
        self.filled = np.zeros(n_samples, dtype=bool)

    def put(self, rows: slice, W_b: FloatArray) -> None:
        """Store the rows of the global samples ``rows``."""
        self.rows[rows] = W_b
        self.filled[rows] = True

    def get(self, rows: slice) -> FloatArray | None:
        """The rows when every one of them is stored, else None."""
        return self.rows[rows] if self.filled[rows].all() else None


def chunks(start: int, stop: int, size: int = CHUNK_SAMPLES) -> Iterator[slice]:
    """Consecutive slices of at most ``size`` samples covering ``[start, stop)``."""
    for begin in range(start, stop, size):
        yield slice(begin, min(begin + size, stop))


class LimbDynamics:
    """One limb's equations H(q, q̇, q̈; ω, ω̇, f)·δ = τ on the analysis's conditioned signals.

    Args:
        regressor: the limb's regressor (its friction terms and rotation option).
        motion: how the body's motion is taken from the signals.
        joint_names: the column order of the conditioned joint arrays.
        base: the limb's base parameters (None until they are found; :meth:`with_base`).
    """

    def __init__(self, regressor: LimbRegressor, motion: MotionPolicy,
                 joint_names: tuple[str, ...], base: BaseParameters | None = None) -> None:
        self.regressor = regressor
        self.motion = motion
        self.joint_names = joint_names
        self.columns = [joint_names.index(j) for j in regressor.limb.joints]
        self._base = base

    @property
    def limb(self) -> Limb:
        """The limb."""
        return self.regressor.limb

    @property
    def base(self) -> BaseParameters:
        """The limb's base parameters.

        Raises:
            IdentificationError: they were not found (no identification ran).
        """
        if self._base is None:
            raise IdentificationError(
                f"limb {self.limb.name}: no base parameters (no identification ran); predict "
                "with standard parameters (predict_standard)"
            )
        return self._base

    def with_base(self, base: BaseParameters) -> LimbDynamics:
        """The same equations with their base parameters."""
        if base.standard_names != self.regressor.parameter_names:
            raise IdentificationError(
                f"limb {self.limb.name}: the base parameters were found for other standard "
                "parameters than this regressor's; use the analysis's own options"
            )
        return LimbDynamics(self.regressor, self.motion, self.joint_names, base)

    def find_base(self, values: StructureValues, *, body_rotates: bool) -> LimbDynamics:
        """These equations with the base parameters of their regressor on ``values`` (the
        sampled moving samples of the identification part).

        Without ``body_rotates`` the structure is found without the body's rotation: gyro noise
        and bias alone would make rotation-only parameters look identifiable, with condition
        numbers of 1e5.
        """
        motion = values.motion
        if not body_rotates:
            zeros = np.zeros_like(motion.angular_velocity)
            motion = BaseMotion(zeros, zeros, motion.specific_force)
        W = self.regressor.inverse_dynamics(values.q, values.dq, values.ddq, motion)
        base = compute_base_parameters(W.reshape(-1, W.shape[-1]), self.regressor.parameter_names,
                                       self.regressor.link_of_parameter)
        return self.with_base(base)

    def structure_values(self, signals: ConditionedSignals, rows: Rows,
                         used: NDArray[np.bool_]) -> StructureValues:
        """What :meth:`find_base` needs at ``rows`` of ``signals``; ``used`` (K, n): where each
        joint's row is used there."""
        q, dq, ddq, tau = self.joint_signals(signals, rows)
        return StructureValues(q, dq, ddq, self.motion.motion(signals, rows), tau, used)

    def joint_signals(self, signals: ConditionedSignals, rows: Rows
                      ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(K, n) q, q̇, q̈ and τ of the limb's joints at ``rows``."""
        cols = self.columns
        return (signals.q[rows][:, cols], signals.dq[rows][:, cols],
                signals.ddq[rows][:, cols], signals.tau[rows][:, cols])

    def standard_rows(self, signals: ConditionedSignals, rows: Rows,
                      motion: BaseMotion | None = None) -> FloatArray:
        """(K, n, p) standard-parameter regressor rows at ``rows`` (``motion``: the body's
        motion there, default from the signals)."""
        q, dq, ddq, _ = self.joint_signals(signals, rows)
        if motion is None:
            motion = self.motion.motion(signals, rows)
        return self.regressor.inverse_dynamics(q, dq, ddq, motion)

    def base_rows(self, signals: ConditionedSignals, rows: Rows,
                  motion: BaseMotion | None = None) -> FloatArray:
        """(K, n, n_b) base-parameter regressor rows at ``rows``: ``base.reduce`` of
        :meth:`standard_rows`, its columns evaluated alone."""
        q, dq, ddq, _ = self.joint_signals(signals, rows)
        if motion is None:
            motion = self.motion.motion(signals, rows)
        return self.regressor.inverse_dynamics_many(q, dq, ddq, [motion],
                                                    columns=self.base.independent)[0]

    def predict(self, signals: ConditionedSignals, parameters: Mapping[str, FloatArray], *,
                cache: RowCache | None = None, chunk: int = CHUNK_SAMPLES
                ) -> dict[str, FloatArray]:
        """key -> (N, n) torque [N·m] predicted with each (n_b,) base-parameter vector on every
        sample of ``signals`` (rows from ``cache`` where it holds them; ``chunk`` samples of
        rows at a time bound the memory)."""
        n_total = signals.t_s.shape[0]
        out = {key: np.empty((n_total, len(self.columns))) for key in parameters}
        for rows in chunks(0, n_total, chunk):
            W_b = cache.get(rows) if cache is not None else None
            if W_b is None:
                W_b = self.base_rows(signals, rows)
            for key, x in parameters.items():
                out[key][rows] = predict(W_b, x)
        return out

    def predict_standard(self, signals: ConditionedSignals, standard: FloatArray, *,
                         chunk: int = CHUNK_SAMPLES) -> FloatArray:
        """(N, n) torque [N·m] predicted with a (p,) standard-parameter vector on every sample
        (e.g. parameters identified on another log)."""
        n_total = signals.t_s.shape[0]
        out = np.empty((n_total, len(self.columns)))
        for rows in chunks(0, n_total, chunk):
            out[rows] = self.standard_rows(signals, rows) @ standard
        return out


__all__ = ["LimbDynamics", "MotionPolicy", "RowCache", "chunks"]
