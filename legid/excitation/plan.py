"""Excitation of a whole robot: one optimized series per limb (``design``), the other joints at
rest, sampled at the output rate and checked against every limit on that grid, with the
prediction (``prediction``) of every limb. :func:`predict_motion` gives the same prediction for
any sampled motion (the recorder's Table II or multisine, for comparison)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid.base_parameters import BaseParameters, structural_base_parameters
from legid.errors import OptionError
from legid.excitation.design import (
    CRITERIA,
    BodyMotion,
    Criterion,
    LimbDesign,
    LimbProblem,
    Progress,
    optimize_limb,
)
from legid.excitation.fourier import FourierSeries, RestingFourier
from legid.excitation.limits import JointLimits
from legid.excitation.noise import SensorNoise, analysis_kept, filtered, sensor_covariance
from legid.excitation.nuisance import force_sensitivity
from legid.excitation.prediction import (
    DEFAULT_HOLDOUT,
    REALISTIC_TORQUE_NOISE,
    Prediction,
    predict,
)
from legid.excitation.reversals import ReversalPlan
from legid.model import RobotModel
from legid.options import ACCEL_BIAS_MODES, AccelBiasMode
from legid.regressors import BaseMotion, LimbRegressor
from legid.schema import STANDARD_GRAVITY

FloatArray = NDArray[np.float64]
#: |q̈| bound of the default design [rad/s²]: `legid-analyze` smooths the torques with its
#: joint filter but computes the regressor from the filtered signals, so a fast, wide motion
#: leaves a torque error of its own (0.5 N·m on paper16's HAA without a bound, 0.03 N·m at
#: 3 rad/s², docs/results.md §8). With the accelerometer bias estimated that error is what is
#: left on an ideal log: 2–3 rad/s² gave the best designs of paper16, and 3 loses less than 2 on
#: go1, whose error is torque noise that faster motions average (docs/results.md §8, 2026-12-17).
DEFAULT_MAX_ACCELERATION = 3.0
_PREDICTION_ROWS = 2000  # rows of a sampled motion the prediction uses (evenly spread)


@dataclass(frozen=True)
class ExcitationSettings:
    """What to design.

    Attributes:
        duration_s: length of the motion [s]; frequency_hz: fundamental [Hz] (rounded so that a
            whole number of periods fills the duration); harmonics: L.
        criterion: ``d-optimal`` (log det of the information, default) or ``condition``.
        starts: random starts per limb; time_budget_s: for the whole robot [s]; seed: of the
            starts. max_acceleration: |q̈| bound [rad/s²] (:data:`DEFAULT_MAX_ACCELERATION`)
            or None.
        synchronized: every joint of a limb reverses at the start and the middle of every
            period only, at least ``min_speed`` [rad/s] fast outside short windows around them
            (:mod:`legid.excitation.reversals`); False: free series (reversing anywhere).
        rate_hz: output sample rate [Hz]. torque_noise: σ_τ of the predictions [N·m];
        holdout: share of the log the analysis holds out (the rest identifies).
        accel_bias: what the analysis will do with the accelerometer's constant bias
            (``legid-analyze``'s option): ``auto``/``on`` estimated with the parameters, so the
            criterion and the predictions are of the θ block with the nuisance columns
            (``nuisance``); ``off``: its 1σ ``accel_bias_std`` per axis [m/s²] propagated (the
            ``d-optimal`` criterion counts it; 0: torque noise only).
    """

    duration_s: float = 20.0
    frequency_hz: float = 0.2
    harmonics: int = 5
    criterion: Criterion = "d-optimal"
    starts: int = 3
    time_budget_s: float = 75.0
    seed: int = 1
    max_acceleration: float | None = DEFAULT_MAX_ACCELERATION
    synchronized: bool = True
    min_speed: float = ReversalPlan.min_speed
    rate_hz: float = 1000.0
    torque_noise: float = REALISTIC_TORQUE_NOISE
    accel_bias: AccelBiasMode = "auto"
    accel_bias_std: float = SensorNoise.accel_bias
    holdout: float = DEFAULT_HOLDOUT

    def validate(self) -> None:
        """Raises OptionError naming the first bad option."""
        checks = (
            ("duration", self.duration_s > 0, "a duration > 0 s"),
            ("base_frequency", self.frequency_hz > 0, "a frequency > 0 Hz"),
            ("harmonics", 2 <= self.harmonics <= 20, "2 to 20 harmonics"),
            ("criterion", self.criterion in CRITERIA, f"one of {', '.join(CRITERIA)}"),
            ("starts", self.starts >= 1, "at least 1 start"),
            ("time_budget", self.time_budget_s > 0, "a budget > 0 s"),
            ("max_acceleration", self.max_acceleration is None or self.max_acceleration > 0,
             "a bound > 0 rad/s²"),
            ("rate", self.rate_hz > 0 and self.rate_hz * self.duration_s >= 2,
             "a rate > 0 Hz giving at least 2 samples"),
            ("torque_noise", self.torque_noise > 0, "a noise > 0 N·m"),
            ("min_speed", self.min_speed > 0, "a speed > 0 rad/s"),
            ("accel_bias", self.accel_bias in ACCEL_BIAS_MODES,
             f"one of {', '.join(ACCEL_BIAS_MODES)}"),
            ("accel_bias_std", self.accel_bias_std >= 0, "a bias ≥ 0 m/s²"),
        )
        for option, ok, expected in checks:
            if not ok:
                value = getattr(self, {"duration": "duration_s", "base_frequency": "frequency_hz",
                                       "time_budget": "time_budget_s", "rate": "rate_hz"}
                                .get(option, option))
                raise OptionError(f"`{option}` must be {expected}; found {value}",
                                  option=option, value=value)

    @property
    def estimate_bias(self) -> bool:
        """The analysis estimates the accelerometer's bias (``accel_bias`` not ``off``)."""
        return self.accel_bias != "off"

    @property
    def reversals(self) -> ReversalPlan | None:
        """The reversal pattern (None: free series)."""
        if not self.synchronized:
            return None
        return ReversalPlan(min_speed=self.min_speed).for_period(1.0 / self.used_frequency_hz)

    @property
    def periods(self) -> int:
        """Whole periods in the duration."""
        return max(1, round(self.duration_s * self.frequency_hz))

    @property
    def used_frequency_hz(self) -> float:
        """The fundamental actually used: periods / duration [Hz]."""
        return self.periods / self.duration_s

    @property
    def identification_samples(self) -> float:
        """Samples the analysis identifies from: (1 − holdout) · duration · rate."""
        return (1.0 - self.holdout) * self.duration_s * self.rate_hz


@dataclass(frozen=True)
class Trajectory:
    """A sampled joint trajectory.

    Attributes:
        t_s: (T,) [s] from 0; joint_names: (J,); q, dq, ddq: (T, J) [rad, rad/s, rad/s²].
    """

    t_s: FloatArray
    joint_names: tuple[str, ...]
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray

    def columns(self, joints: Sequence[str]) -> tuple[FloatArray, FloatArray, FloatArray]:
        """q, q̇, q̈ (T, len(joints)) of ``joints`` (by name)."""
        index = [self.joint_names.index(j) for j in joints]
        return self.q[:, index], self.dq[:, index], self.ddq[:, index]


@dataclass(frozen=True)
class LimbExcitation:
    """One limb's designed series, its base parameters and what it promises."""

    name: str
    joints: tuple[str, ...]
    base: BaseParameters
    design: LimbDesign
    prediction: Prediction
    start_prediction: Prediction


@dataclass(frozen=True)
class Excitation:
    """The designed excitation of a robot (``limbs``: the optimized ones, in model order)."""

    settings: ExcitationSettings
    trajectory: Trajectory
    limbs: Mapping[str, LimbExcitation]
    rest: Mapping[str, float] = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary (series coefficients, predictions, optimization)."""
        s = self.settings
        return {
            "criterion": s.criterion,
            "duration_s": s.duration_s,
            "frequency_hz": s.used_frequency_hz,
            "periods": s.periods,
            "harmonics": s.harmonics,
            "seed": s.seed,
            "rate_hz": s.rate_hz,
            "noise_model": {"torque_noise_nm": s.torque_noise,
                            "identification_samples": s.identification_samples,
                            "holdout": s.holdout,
                            "bound": "Cramér–Rao bound of torque-sensor noise only",
                            "accel_bias": s.accel_bias,
                            "accel_bias_std_m_s2": s.accel_bias_std},
            "reversals": (s.reversals.describe() if s.reversals is not None
                          else "free (no reversal pattern)"),
            "rest_posture": dict(self.rest),
            "limbs": {
                name: {
                    "joints": list(limb.joints),
                    "series": limb.design.series.describe(),
                    "optimization": {
                        "starts": limb.design.starts, "iterations": limb.design.iterations,
                        "seconds": limb.design.seconds, "shrink": limb.design.shrink,
                        "stopped_by_time_budget": limb.design.stopped_by_budget,
                    },
                    "start": limb.start_prediction.to_dict(limb.base),
                    "optimized": limb.prediction.to_dict(limb.base),
                }
                for name, limb in self.limbs.items()
            },
        }


def hang(model: RobotModel) -> BodyMotion:
    """The body welded upright: the IMU reads only the specific force +g up."""
    up = model.imu_rotation_in_base.T @ np.array([0.0, 0.0, STANDARD_GRAVITY])
    return lambda t: BaseMotion.fixed(np.size(t), up)


def design_excitation(
    model: RobotModel,
    settings: ExcitationSettings,
    *,
    limbs: Sequence[str] | None = None,
    body: BodyMotion | None = None,
    progress: Progress | None = None,
) -> Excitation:
    """Design the excitation of ``limbs`` (default all) of ``model``; other joints rest.

    Raises:
        OptionError: a bad setting or limb name. ModelError: no motion within the limits.
    """
    settings.validate()
    names = [limb.name for limb in model.limbs]
    chosen = list(limbs if limbs else names)
    unknown = [name for name in chosen if name not in names]
    if unknown:
        raise OptionError(f"no limb {unknown[0]!r}; `limb` must be among {', '.join(names)}",
                          option="limb", value=unknown[0])
    body = body or hang(model)
    moving = body is not None and not _is_fixed(body)
    rng = np.random.default_rng(settings.seed)
    f = settings.used_frequency_hz
    t = np.arange(round(settings.duration_s * settings.rate_hz)) / settings.rate_hz
    J = len(model.joint_names)
    q = np.zeros((t.size, J))
    dq, ddq = np.zeros_like(q), np.zeros_like(q)
    all_limits = JointLimits.from_model(model, model.joint_names)
    rest = np.clip(0.0, all_limits.lower, all_limits.upper)
    q[:] = rest
    out: dict[str, LimbExcitation] = {}
    budget = settings.time_budget_s / len(chosen)
    for i, name in enumerate(chosen):
        limb = model.limb(name)
        regressor = LimbRegressor(model, name)
        base = structural_base_parameters(regressor, moving_base=moving, seed=settings.seed)
        limits = JointLimits.from_model(model, limb.joints,
                                        max_acceleration=settings.max_acceleration)
        fourier = RestingFourier(len(limb.joints), settings.harmonics, f)
        problem = LimbProblem(regressor, base, limits, fourier, body,
                              criterion=settings.criterion, reversals=settings.reversals,
                              accel_bias=settings.accel_bias_std,
                              bias_mode=settings.accel_bias,
                              identification_samples=settings.identification_samples,
                              torque_noise=settings.torque_noise)
        if progress is not None:
            progress(f"limb {name} ({i + 1}/{len(chosen)}): {len(limb.joints)} joints, "
                     f"{base.rank} base parameters, {fourier.size} coefficients")
        _, design = optimize_limb(problem, rng, starts=settings.starts, time_budget_s=budget,
                                  progress=progress)
        series, shrink = _checked(regressor, problem.delta, limits, design.series, body,
                                  settings.rate_hz)
        design = dataclasses.replace(design, series=series, shrink=shrink)
        cols = [model.joint_names.index(j) for j in limb.joints]
        q[:, cols], dq[:, cols], ddq[:, cols] = series.evaluate(t)
        values = base.values(problem.delta)
        after = _predict_series(regressor, base, series, body, values, settings)
        before = _predict_series(regressor, base, design.start, body, values, settings)
        out[name] = LimbExcitation(name, limb.joints, base, design, after, before)
    # Exact zeros at the ends (the series is at rest at every whole period; round-off aside).
    dq[0], ddq[0] = 0.0, 0.0
    trajectory = Trajectory(t, model.joint_names, q, dq, ddq)
    for name, limb_excitation in out.items():
        errors = sensor_errors(model, name, limb_excitation.base, trajectory, settings, body)
        out[name] = dataclasses.replace(limb_excitation, prediction=dataclasses.replace(
            limb_excitation.prediction, sensor_errors=errors))
    rest_map = {j: float(rest[k]) for k, j in enumerate(model.joint_names)
                if not any(j in out[n].joints for n in out)}
    return Excitation(settings, trajectory, out, rest_map)


def _is_fixed(body: BodyMotion) -> bool:
    m = body(np.linspace(0.0, 1.0, 5))
    return bool(np.all(m.angular_velocity == 0) and np.all(m.angular_acceleration == 0)
                and np.all(m.specific_force == m.specific_force[0]))


def _predict_series(regressor: LimbRegressor, base: BaseParameters, series: FourierSeries,
                    body: BodyMotion, values: FloatArray,
                    settings: ExcitationSettings) -> Prediction:
    """The prediction of one period of ``series`` (sampled at the output rate, the samples
    the analysis keeps only)."""
    t = np.arange(max(2, round(series.period_s * settings.rate_hz))) / settings.rate_hz
    q, dq, ddq = series.evaluate(t)
    rows, mask, share = analysis_rows(dq, settings.rate_hz, _PREDICTION_ROWS, periodic=True)
    W_b = base.reduce(regressor.inverse_dynamics(q[rows], dq[rows], ddq[rows], body(t[rows])))
    W_b = W_b * mask[:, :, None]
    any_share = rows.size and float(np.mean(analysis_kept(dq, settings.rate_hz,
                                                          periodic=True).any(axis=1)))
    return predict(W_b, values,
                   identification_samples=any_share * settings.identification_samples,
                   torque_noise=settings.torque_noise, kept_share=share,
                   nuisance=_nuisance(regressor, q[rows], mask, settings))


def _nuisance(regressor: LimbRegressor, q: FloatArray, mask: NDArray[np.bool_],
              settings: ExcitationSettings) -> FloatArray | None:
    """The bias' nuisance columns J (K, n, 3) on rows at ``q`` (K, n) kept per ``mask``, or
    None when the analysis will not estimate the bias."""
    if not settings.estimate_bias:
        return None
    standard = regressor.model.standard_parameters()
    delta = np.array([standard.get(p, 0.0) for p in regressor.parameter_names])
    return force_sensitivity(regressor, delta, q, partials=False)[0] * mask[:, :, None]


def _checked(regressor: LimbRegressor, delta: FloatArray, limits: JointLimits,
             series: FourierSeries, body: BodyMotion, rate_hz: float
             ) -> tuple[FourierSeries, float]:
    """The series shrunk about its mean posture until every limit holds at ``rate_hz`` over a
    period, and the factor applied."""
    t = np.arange(max(2, round(series.period_s * rate_hz))) / rate_hz
    motion = body(t)
    scale = 1.0
    current = series
    for _ in range(200):
        q, dq, ddq = current.evaluate(t)
        tau = regressor.inverse_dynamics(q, dq, ddq, motion) @ delta
        if limits.violation(q, dq, ddq, tau)[0] <= 0:
            return current, scale
        scale *= 0.99
        current = FourierSeries(series.q0, series.a * scale, series.b * scale,
                                series.frequency_hz)
    worst, what = limits.violation(q, dq, ddq, tau)
    raise OptionError(f"limb {regressor.limb.name}: the motion exceeds the {what} by "
                      f"{worst:.1%}; lower `max_acceleration` or `harmonics`",
                      option="harmonics")


def predict_motion(
    model: RobotModel,
    trajectory: Trajectory,
    limbs: Sequence[str],
    settings: ExcitationSettings,
    *,
    body: BodyMotion | None = None,
    bases: Mapping[str, BaseParameters] | None = None,
    sensors: bool = True,
) -> dict[str, Prediction]:
    """The prediction of a sampled motion for each of ``limbs`` (its identification part: the
    first 1 − holdout of the samples), with the base parameters ``bases`` when given;
    ``sensors``: with the standard errors under every sensor's noise."""
    body = body or hang(model)
    n_id = max(2, int((1.0 - settings.holdout) * trajectory.t_s.size))
    rate = (trajectory.t_s.size - 1) / max(float(trajectory.t_s[-1] - trajectory.t_s[0]), 1e-12)
    out = {}
    for name in limbs:
        limb = model.limb(name)
        regressor = LimbRegressor(model, name)
        base = (bases or {}).get(name) or structural_base_parameters(regressor, moving_base=False)
        q, dq, ddq = (a[:n_id] for a in trajectory.columns(limb.joints))
        rows, mask, share = analysis_rows(dq, rate, _PREDICTION_ROWS, periodic=False)
        W = regressor.inverse_dynamics(q[rows], dq[rows], ddq[rows], body(trajectory.t_s[rows]))
        W = W * mask[:, :, None]
        any_share = float(np.mean(analysis_kept(dq, rate).any(axis=1)))
        standard = model.standard_parameters()
        delta = np.array([standard.get(p, 0.0) for p in regressor.parameter_names])
        out[name] = predict(base.reduce(W), base.values(delta),
                            identification_samples=any_share * settings.identification_samples,
                            torque_noise=settings.torque_noise, kept_share=share,
                            nuisance=_nuisance(regressor, q[rows], mask, settings),
                            sensor_errors=(sensor_errors(model, name, base, trajectory,
                                                         settings, body)
                                           if sensors else None))
    return out


def sensor_errors(model: RobotModel, limb: str, base: BaseParameters, trajectory: Trajectory,
                  settings: ExcitationSettings, body: BodyMotion) -> FloatArray:
    """(n_b,) predicted standard errors of ``direct`` on the identification part of
    ``trajectory`` under the `realistic` sensors (torque noise: the settings')
    (:func:`legid.excitation.noise.sensor_covariance`)."""
    regressor = LimbRegressor(model, limb)
    n_id = max(2, int((1.0 - settings.holdout) * trajectory.t_s.size))
    rate = (trajectory.t_s.size - 1) / max(float(trajectory.t_s[-1] - trajectory.t_s[0]), 1e-12)
    q, dq, ddq = (a[:n_id] for a in trajectory.columns(model.limb(limb).joints))
    if n_id > 2 * rate * SensorNoise.window_s:  # as the analysis sees it (stiction chatter)
        q, dq, ddq = filtered(q, rate)
    standard = model.standard_parameters()
    delta = np.array([standard.get(p, 0.0) for p in regressor.parameter_names])
    cov = sensor_covariance(regressor, base, base.values(delta), q, dq, ddq,
                            body(trajectory.t_s[:n_id]), analysis_kept(dq, rate), rate,
                            _sensors(settings, still=_is_fixed(body)),
                            accel_bias=settings.accel_bias)
    return np.sqrt(np.clip(np.diag(cov), 0.0, None))


def _sensors(settings: ExcitationSettings, *, still: bool) -> SensorNoise:
    """The `realistic` sensors of the predictions. A still body (welded): `legid-analyze` takes
    the gravity once from the whole log, so the gyro enters no equation and the
    accelerometer's white noise averages out (what is left of it is constant: a bias)."""
    noise = SensorNoise(torque=settings.torque_noise, accel_bias=settings.accel_bias_std)
    if still:
        noise = dataclasses.replace(noise, gyro_density=0.0, gyro_bias=0.0, accel_density=0.0)
    return noise


def analysis_rows(dq: FloatArray, rate_hz: float, most: int, *, periodic: bool
                  ) -> tuple[NDArray[np.intp], NDArray[np.bool_], float]:
    """Up to ``most`` sample indices, evenly spread over the samples of velocities ``dq``
    (T, n) [rad/s] where ``legid-analyze`` keeps some joint's row
    (:func:`legid.excitation.noise.analysis_kept`), the per-joint mask (len, n) of those
    samples, and the share of rows kept."""
    kept = analysis_kept(dq, rate_hz, periodic=periodic)
    index = np.flatnonzero(kept.any(axis=1))
    share = float(kept.mean())
    if index.size == 0:
        rows = np.arange(min(2, dq.shape[0]))
        return rows, np.zeros((rows.size, dq.shape[1]), dtype=bool), 0.0
    pick = np.unique(np.linspace(0, index.size - 1, min(index.size, most)).round()
                     .astype(np.intp))
    return index[pick], kept[index[pick]], share
