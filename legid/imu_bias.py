"""The IMU's constant residual biases in the standard errors (``AnalysisOptions.imu_bias_std``).

A constant bias b of the gyro or the accelerometer is the same in every batch of rows, so no
residual-based error (jackknife, iid) can see it. Its effect on an estimate is found to first
order by re-running the estimator on rows evaluated with the base motion shifted by σ along one
axis of one sensor (:class:`ImuBiasShift`): Δθ ≈ Σ_i J_i b_i with J_i σ_i the change of the
estimate, so the covariance gains Σ_i (J_i σ_i)(J_i σ_i)ᵀ (:func:`add_bias_covariance`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal, TypeVar

import numpy as np
from numpy.typing import NDArray

from legid.identification import MethodResult
from legid.regressors import BaseMotion

FloatArray = NDArray[np.float64]
ImuSensor = Literal["gyro", "accelerometer"]
K = TypeVar("K", bound=str)


@dataclass(frozen=True)
class ImuBiasShift:
    """A constant offset of one IMU sensor along one of its axes.

    Attributes:
        sensor: ``"gyro"`` (ω [rad/s]) or ``"accelerometer"`` (specific force [m/s²]).
        axis: 0, 1 or 2 (x, y, z of the IMU frame).
        sigma: the offset [rad/s or m/s²], the bias's 1σ.
    """

    sensor: ImuSensor
    axis: int
    sigma: float

    def specific_force_offset(self) -> FloatArray | None:
        """(3,) the accelerometer offset [m/s²] (IMU axes), or None for a gyro shift. The rows
        are affine in the specific force, so such a shift is added to the measured rows
        (``LimbRegressor.specific_force_rows``) instead of evaluating them again."""
        if self.sensor != "accelerometer":
            return None
        d = np.zeros(3)
        d[self.axis] = self.sigma
        return d

    def apply(self, motion: BaseMotion) -> BaseMotion:
        """``motion`` with this sensor's reading offset by ``sigma`` along ``axis``."""
        d = np.zeros(3)
        d[self.axis] = self.sigma
        if self.sensor == "gyro":
            return BaseMotion(motion.angular_velocity + d, motion.angular_acceleration,
                              motion.specific_force)
        return BaseMotion(motion.angular_velocity, motion.angular_acceleration,
                          motion.specific_force + d)


def bias_shifts(imu_bias_std: tuple[float, float] | None) -> tuple[ImuBiasShift, ...]:
    """One shift per axis of every sensor with a nonzero σ (gyro first), or none."""
    if imu_bias_std is None:
        return ()
    gyro, accel = imu_bias_std
    sensors: tuple[tuple[ImuSensor, float], ...] = (("gyro", gyro), ("accelerometer", accel))
    return tuple(ImuBiasShift(sensor, axis, sigma)
                 for sensor, sigma in sensors if sigma > 0 for axis in range(3))


def add_bias_covariance(
    results: Mapping[K, MethodResult],
    reference: Mapping[K, MethodResult],
    shifted: list[dict[K, MethodResult]],
) -> dict[K, MethodResult]:
    """``results`` with every shift's effect added to the covariance and the standard errors.

    Args:
        results: the estimates on the measured rows.
        reference: what the shifted runs are compared with (the same estimators as the
            shifted runs: plain where ``results`` were corrected for errors in variables).
        shifted: per :class:`ImuBiasShift`, the estimates on the shifted rows.
    """
    out: dict[K, MethodResult] = {}
    for method, result in results.items():
        d = np.array([run[method].fitted_parameters - reference[method].fitted_parameters
                      for run in shifted])
        covariance = result.covariance + d.T @ d
        out[method] = dataclasses.replace(result, covariance=covariance,
                                          std_errors=np.sqrt(np.diag(covariance)))
    return out


__all__ = ["ImuBiasShift", "ImuSensor", "add_bias_covariance", "bias_shifts"]
