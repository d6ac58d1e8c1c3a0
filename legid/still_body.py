"""A still body (welded, on a bench): gravity once from the whole log instead of the IMU per sample.

When the body does not move, the IMU's per-sample angular velocity and specific force add only
their noise to the regressors: the model is exact with ω = ω̇ = 0 and the specific force the
whole log's mean (the gravity direction, with the accelerometer's constant bias in it as in
every sample). ``AnalysisOptions.still_body`` chooses: ``"on"``, ``"off"``, or ``"auto"`` (the
default), which takes the body as still when the conditioned gyro and accelerometer show no
motion that the model would miss (:data:`STILL_GYRO_SPREAD_RAD_S`,
:data:`STILL_GYRO_MEAN_RAD_S`, :data:`STILL_FORCE_SPREAD_M_S2`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legid.limb_dynamics import MotionPolicy
from legid.sampling import rotation_spread
from legid.schema import STANDARD_GRAVITY
from legid.survey import Survey

#: Largest spread (RMS about the mean) of the filtered gyro [rad/s] of a still body. A MEMS
#: gyro's noise after the analysis's filter is ~1e-3 rad/s (BMI088, docs/sensors.md); at
#: 0.01 rad/s a body's angular acceleration at 1 Hz moves a point 0.3 m away by < 0.02 m/s².
STILL_GYRO_SPREAD_RAD_S = 0.01
#: Largest mean gyro [rad/s] of a still body: above an uncalibrated MEMS bias (1 °/s 1σ per axis:
#: 0.03 rad/s in norm, 0.09 at 3σ), below a deliberate rotation.
STILL_GYRO_MEAN_RAD_S = 0.2
#: Largest spread (RMS about the mean, norm over the axes) of the filtered specific force
#: [m/s²] of a still body: 0.5 % of g. The filtered accelerometer noise is ~0.01 m/s²; a shaken
#: or walking body exceeds 0.5 m/s².
STILL_FORCE_SPREAD_M_S2 = 0.05
#: Relative difference between a still body's mean specific force and standard gravity above
#: which the accelerometer's units or scale are suspect (local g varies by 0.5 %, a residual
#: MEMS bias by 0.1 %).
GRAVITY_MISMATCH = 0.02


@dataclass(frozen=True)
class BodyMotion:
    """How much the IMU saw the body move (the conditioned signals, whole log).

    Attributes:
        gyro_spread: RMS of the gyro about its mean over the identification part [rad/s].
        gyro_mean: norm of the gyro's mean [rad/s].
        force_mean: (3,) the mean specific force in the IMU axes [m/s²].
        force_spread: RMS about the mean of the specific force, norm over the axes [m/s²].
    """

    gyro_spread: float
    gyro_mean: float
    force_mean: np.ndarray
    force_spread: float

    @classmethod
    def of(cls, survey: Survey, n_identification: int) -> BodyMotion:
        """From pass 1's sums and gyro sample."""
        n = max(1, survey.force_n)
        mean = survey.force_sum / n
        variance = np.maximum(survey.force_sq_sum / n - mean**2, 0.0)
        _, gyro = survey.rotation.items(below=n_identification)
        gyro_mean = (0.0 if gyro is None or gyro.omega.shape[0] == 0
                     else float(np.linalg.norm(gyro.omega.mean(axis=0))))
        return cls(rotation_spread(survey.rotation, n_identification), gyro_mean,
                   np.asarray(mean, dtype=np.float64), float(np.sqrt(variance.sum())))

    def is_still(self) -> bool:
        """Whether the body counts as still (every threshold of this module met)."""
        return (self.gyro_spread <= STILL_GYRO_SPREAD_RAD_S
                and self.gyro_mean <= STILL_GYRO_MEAN_RAD_S
                and self.force_spread <= STILL_FORCE_SPREAD_M_S2)

    def describe(self) -> str:
        """The figures, for messages."""
        return (f"gyro spread {self.gyro_spread:.2g} rad/s, mean {self.gyro_mean:.2g} rad/s; "
                f"specific-force spread {self.force_spread:.2g} m/s²")


def still_motion(motion: BodyMotion, *, asked: bool) -> tuple[MotionPolicy, list[str]]:
    """ω = ω̇ = 0 and the specific force the whole log's mean; with a warning when the body was
    said to be still (``asked``, ``still_body="on"``) but the IMU shows it moving."""
    warnings = []
    magnitude = float(np.linalg.norm(motion.force_mean))
    if abs(magnitude - STANDARD_GRAVITY) > GRAVITY_MISMATCH * STANDARD_GRAVITY:
        warnings.append(f"the still body's mean specific force is {magnitude:.4g} m/s², not "
                        f"g ≈ {STANDARD_GRAVITY:.4g}: check the accelerometer's units (m/s²) "
                        "and scale; the gravity load is taken as measured")
    if asked and not motion.is_still():
        warnings.append(f"`still_body` was asked, but the IMU shows motion ({motion.describe()})"
                        ": the model leaves the body's motion out")
    return MotionPolicy(from_imu=False, up_in_imu=motion.force_mean, still=True), warnings


__all__ = [
    "GRAVITY_MISMATCH",
    "STILL_FORCE_SPREAD_M_S2",
    "STILL_GYRO_MEAN_RAD_S",
    "STILL_GYRO_SPREAD_RAD_S",
    "BodyMotion",
    "still_motion",
]
