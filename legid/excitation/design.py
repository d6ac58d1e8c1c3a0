"""Optimized excitation of one limb: a resting Fourier series (``fourier``) whose base regressor
is best for a criterion, under the joint limits (``limits``), with scipy's SLSQP.

The criterion is evaluated on M samples of one period (the series is periodic, so a whole number
of periods has the same information per sample): ``d-optimal`` maximises log det(W_bᵀW_b / M),
``condition`` minimises log cond(W_b). Position, velocity and acceleration are linear in the free
vector x (exact Jacobians); the rigid-body torque τ = H(q, q̇, q̈)·δ (the URDF's standard
parameters, body welded or moving as given) and the criterion are differentiated by forward
differences in one batch of regressor rows. Every start is a random feasible series; the best
feasible optimum over the starts is kept, and the result is checked on a fine grid and shrunk
towards its mean posture until every limit holds there.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from legid.base_parameters import BaseParameters
from legid.errors import ModelError
from legid.excitation.fourier import FourierSeries, RestingFourier, random_start
from legid.excitation.limits import EFFORT_SHARE, JointLimits
from legid.excitation.nuisance import (
    force_sensitivity,
    marginal_bias_term,
    project_out,
    projected_partials,
    propagated_bias_term,
)
from legid.excitation.prediction import log_det_and_condition
from legid.excitation.reversals import ReversalPlan, reversal_start
from legid.options import AccelBiasMode
from legid.regressors import BaseMotion, LimbRegressor

FloatArray = NDArray[np.float64]
Criterion = Literal["d-optimal", "condition"]
CRITERIA: tuple[Criterion, ...] = ("d-optimal", "condition")
#: A body motion: times (T,) [s] -> the IMU's readings at those times.
BodyMotion = Callable[[FloatArray], BaseMotion]
Progress = Callable[[str], None]

_FD_STEP = 1e-6
_FEASIBLE = 1e-6  # relative excess accepted as feasible (SLSQP's own tolerance)
_SPEED_TOLERANCE = 0.05  # relative shortfall of the reversal pattern's speed floor accepted
_NEAR_FEASIBLE = 0.02  # relative excess of an iterate kept as a candidate (shrunk afterwards)
_RESTARTS = 2  # SLSQP runs from a start's best iterate after a failed line search
_START_REACH = 0.35  # a start swings over this share of each joint's usable half-range
_MAX_START_REACH = 0.6  # [rad]


@dataclass(frozen=True)
class LimbDesign:
    """The optimized series of one limb and how it was found.

    Attributes:
        series: the series (its joints in the limb's order).
        criterion_value: the criterion at the optimum (log det, or log cond).
        start: the random start the optimum came from; start_value: its criterion.
        starts: random starts run; iterations: SLSQP iterations over all starts.
        seconds: wall time [s]; shrink: factor applied to the amplitudes to meet the limits on
            the fine grid (1: none); stopped_by_budget: the time budget cut a start short.
    """

    series: FourierSeries
    criterion_value: float
    start: FourierSeries
    start_value: float
    starts: int
    iterations: int
    seconds: float
    shrink: float
    stopped_by_budget: bool


class LimbProblem:
    """Criterion and constraints of one limb's series on a grid of one period."""

    def __init__(
        self,
        regressor: LimbRegressor,
        base: BaseParameters,
        limits: JointLimits,
        fourier: RestingFourier,
        body: BodyMotion,
        *,
        criterion: Criterion = "d-optimal",
        reversals: ReversalPlan | None = None,
        accel_bias: float = 0.0,
        bias_mode: AccelBiasMode = "auto",
        identification_samples: float = 15000.0,
        torque_noise: float = 0.05,
        samples: int = 120,
        constraint_samples: int = 200,
    ) -> None:
        self.regressor, self.base, self.limits, self.fourier = regressor, base, limits, fourier
        self.criterion = criterion
        self.reversals = reversals
        period = 1.0 / fourier.frequency_hz
        self.t = criterion_times(period, samples, reversals)
        # The accelerometer bias b (σ ``accel_bias`` per axis) as the analysis' ``bias_mode``
        # treats it (``nuisance``): "on" estimated (the θ block, rows projected off its
        # columns), "auto" estimated under its prior, "off" propagated; κ = (N/M) σ_β²/σ_τ².
        self.bias_mode: AccelBiasMode = bias_mode
        kept = reversals.kept_share(period) if reversals is not None else 1.0
        self.bias_weight = (kept * identification_samples / samples
                            * (accel_bias / torque_noise) ** 2)
        self.project_bias = bias_mode == "on" or (criterion == "condition"
                                                  and bias_mode == "auto" and accel_bias > 0)
        self.body = body(self.t)
        self._P, self._V, self._A = fourier.linear_maps(self.t)
        # ∂(q_j, q̇_j, q̈_j)(t_k)/∂x as (3n, M, size), s = kind·n + j as in the partials.
        self._J = np.concatenate([np.transpose(m, (1, 0, 2)) for m in (self._P, self._V, self._A)])
        tc = np.linspace(0.0, period, constraint_samples, endpoint=False)
        self._tc = tc
        self._linear = _linear_rows(fourier, tc, limits)
        self.directions = np.ones(fourier.n_joints)
        self._speed = (reversals.speed_rows(fourier, tc, self.directions)
                       if reversals is not None else None)
        standard = regressor.model.standard_parameters()
        self.delta = np.array([standard.get(name, 0.0) for name in regressor.parameter_names])
        self._cache: dict[bytes, tuple[float, FloatArray, FloatArray, FloatArray]] = {}

    def set_directions(self, directions: FloatArray) -> None:
        """Each joint's direction (±1) in the first half of a period (with ``reversals``)."""
        self.directions = np.asarray(directions, dtype=np.float64)
        if self.reversals is not None:
            self._speed = self.reversals.speed_rows(self.fourier, self._tc, self.directions)

    # --------------------------------------------------------------- evaluation
    def rows(self, x: FloatArray) -> FloatArray:
        """(M, n, p) regressor rows of the series of ``x`` on the grid."""
        return self._rows_and_partials(x, partials=False)[0]

    def _rows_and_partials(self, x: FloatArray, *, partials: bool = True
                           ) -> tuple[FloatArray, FloatArray]:
        """Rows W (M, n, p) and their partials D (3n, M, n, p) in q_j, q̇_j, q̈_j (forward
        differences in q and q̇; q̈ enters linearly, so its step of 1 is exact)."""
        q, dq, ddq = self._P @ x, self._V @ x, self._A @ x
        M, n = q.shape
        steps = [(0, 0, 0.0)]
        if partials:
            steps += [(kind, j, _FD_STEP if kind < 2 else 1.0)
                      for kind in range(3) for j in range(n)]
        states = [np.array(s, copy=True) for s in (q, dq, ddq)]
        batch: list[list[FloatArray]] = [[], [], []]
        for kind, j, h in steps:
            for k in range(3):
                a = states[k]
                if k == kind and h:
                    a = a.copy()
                    a[:, j] += h
                batch[k].append(a)
        B = len(steps)
        motion = BaseMotion(*(np.tile(a, (B, 1)) for a in (
            self.body.angular_velocity, self.body.angular_acceleration,
            self.body.specific_force)))
        H = self.regressor.inverse_dynamics(np.vstack(batch[0]), np.vstack(batch[1]),
                                            np.vstack(batch[2]), motion)
        H = H.reshape(B, M, n, -1)
        h_steps = np.array([h for _, _, h in steps[1:]])
        D = (H[1:] - H[0]) / h_steps[:, None, None, None] if partials else H[1:]
        return H[0], D


    def value(self, H: FloatArray) -> float:
        """The criterion (to minimise) of rows H (M, n, p)."""
        log_det, cond = log_det_and_condition(self.base.reduce(H))
        if self.criterion == "d-optimal":
            return -log_det if np.isfinite(log_det) else 1e6
        return float(np.log(cond)) if np.isfinite(cond) else 1e6

    def _evaluate(self, x: FloatArray) -> tuple[float, FloatArray, FloatArray, FloatArray]:
        key = np.asarray(x, dtype=np.float64).tobytes()
        if key not in self._cache:
            self._cache.clear()
            self._cache[key] = self._compute(np.asarray(x, dtype=np.float64))
        return self._cache[key]

    def _compute(self, x: FloatArray) -> tuple[float, FloatArray, FloatArray, FloatArray]:
        W, D = self._rows_and_partials(x)
        M, n, _ = W.shape
        Wb, Db = self.base.reduce(W), self.base.reduce(D)
        A = Wb.reshape(M * n, -1)
        force: tuple[FloatArray, FloatArray] | None = None
        if self.project_bias or self.bias_weight > 0:
            force = force_sensitivity(self.regressor, self.delta, self._P @ x)
        K = None
        if self.project_bias:  # the θ block: rows projected off the nuisance columns
            assert force is not None
            A, K = project_out(A, force[0].reshape(M * n, 3))
        U, s, Vt = np.linalg.svd(A, full_matrices=False)
        if s[-1] <= 1e-12 * s[0]:
            value, C = 1e6, np.zeros_like(A)
        elif self.criterion == "d-optimal":
            value = -float(2.0 * np.sum(np.log(s)) - s.size * np.log(M))
            C = -2.0 * (U / s) @ Vt  # d log det = 2 tr((AᵀA)⁻¹ Aᵀ dA)
        else:
            value = float(np.log(s[0] / s[-1]))
            C = np.outer(U[:, 0], Vt[0]) / s[0] - np.outer(U[:, -1], Vt[-1]) / s[-1]
        C3 = C.reshape(M, n, -1)
        if K is not None and force is not None:
            c = projected_partials(C3, K, Db, force[1])
        else:
            c = np.einsum("kjb,skjb->sk", C3, Db)
        if (self.bias_weight > 0 and self.criterion == "d-optimal" and value < 1e6
                and not self.project_bias):
            assert force is not None
            term = marginal_bias_term if self.bias_mode == "auto" else propagated_bias_term
            extra, c_extra = term(Wb, Db, *force, (Vt.T / s**2) @ Vt, self.bias_weight)
            value += extra
            c = c + c_extra
        grad = np.einsum("sk,ski->i", c, self._J)
        finite = np.isfinite(self.limits.effort)
        e = self.limits.effort[finite]
        tau = (W @ self.delta)[:, finite] / e  # (M, m)
        dtau = (D @ self.delta)[:, :, finite] / e  # (3n, M, m)
        jac = np.einsum("skm,ski->kmi", dtau, self._J).reshape(-1, x.size)
        effort = np.concatenate([(1.0 - tau).ravel(), (1.0 + tau).ravel()])
        return value, grad, effort, np.vstack([-jac, jac])

    def objective(self, x: FloatArray) -> float:
        return self._evaluate(x)[0]

    def gradient(self, x: FloatArray) -> FloatArray:
        return self._evaluate(x)[1]

    def linear_constraints(self, *, speed: bool = True) -> list[dict[str, object]]:
        """The linear constraints: limits on q, q̇, q̈ and (``speed``) the reversal pattern."""
        out: list[dict[str, object]] = []
        pairs = [self._linear] + ([self._speed] if speed and self._speed is not None else [])
        for G, h in pairs:
            if G.shape[0]:
                out.append({"type": "ineq", "fun": lambda x, G=G, h=h: G @ x + h,
                            "jac": lambda x, G=G: G})
        return out

    def constraints(self, *, speed: bool = True) -> list[dict[str, object]]:
        """SLSQP inequality constraints (g(x) ≥ 0, scaled by the limits)."""
        out = self.linear_constraints(speed=speed)
        if np.isfinite(self.limits.effort).any():
            out.append({"type": "ineq", "fun": lambda x: self._evaluate(x)[2],
                        "jac": lambda x: self._evaluate(x)[3]})
        return out

    def excess(self, x: FloatArray, *, speed: bool = True) -> float:
        """Largest relative constraint violation on the grids (≤ 0: feasible); ``speed``:
        the reversal pattern's speed floor included."""
        values = [c["fun"](x) for c in self.linear_constraints(speed=speed)]  # type: ignore[operator]
        finite = np.isfinite(self.limits.effort)
        if finite.any():
            tau = (self.rows(x) @ self.delta)[:, finite] / self.limits.effort[finite]
            values.append(1.0 - np.abs(tau))
        return float(-min((float(np.min(v)) for v in values if np.size(v)), default=0.0))

    def project(self, x: FloatArray, *, slack: float = 0.05) -> FloatArray:
        """The point nearest ``x`` (L1 distance of the scaled coefficients) that meets the
        linear constraints with ``slack`` to spare (a linear program, HiGHS): a feasible start
        for the reversal pattern. Returns ``x`` when there is none."""
        rows = [c["jac"](x) for c in self.linear_constraints()]  # type: ignore[operator]
        offsets = [c["fun"](x) - c["jac"](x) @ x  # type: ignore[operator]
                   for c in self.linear_constraints()]
        G, h = np.vstack(rows), np.concatenate(offsets)
        n = x.size
        scale = np.maximum(np.abs(x), 1e-2)
        # variables (x, u): minimise Σ u/scale with u ≥ |x − x0|, G x + h ≥ slack.
        eye = np.eye(n)
        A_ub = np.block([[-G, np.zeros((G.shape[0], n))], [eye, -eye], [-eye, -eye]])
        # no slack on the sign rows (h = 0): near the rest instants q̇ ~ t² is tiny.
        b_ub = np.concatenate([h - slack * (h != 0), x, -x])
        cost = np.concatenate([np.zeros(n), 1.0 / scale])
        bounds = _bounds(self)
        result = scipy.optimize.linprog(
            cost, A_ub=A_ub, b_ub=b_ub, method="highs",
            bounds=list(zip(bounds.lb, bounds.ub, strict=True)) + [(0.0, None)] * n)
        return np.asarray(result.x[:n], dtype=np.float64) if result.success else x


def criterion_times(period_s: float, samples: int, reversals: ReversalPlan | None
                    ) -> FloatArray:
    """``samples`` times [s] of one period, evenly spread over the samples the analysis keeps
    (every time without ``reversals``)."""
    if reversals is None:
        return np.linspace(0.0, period_s, samples, endpoint=False)
    fine = np.linspace(0.0, period_s, 20 * samples, endpoint=False)
    kept = fine[reversals.kept(fine, period_s)]
    if kept.size < samples:
        raise ModelError(f"the reversal windows leave {kept.size / fine.size:.0%} of a "
                         f"{period_s:g} s period; lower `base_frequency` (longer periods)")
    return np.asarray(kept[np.linspace(0, kept.size - 1, samples).round().astype(np.intp)])


def _linear_rows(fourier: RestingFourier, t: FloatArray, limits: JointLimits
                 ) -> tuple[FloatArray, FloatArray]:
    """G, h with G x + h ≥ 0 for the position, velocity and acceleration limits at ``t``."""
    P, V, A = fourier.linear_maps(t)
    rows, offsets = [], []
    for maps, lower, upper in (
        (P, limits.lower, limits.upper),
        (V, -limits.velocity, limits.velocity),
        (A, -limits.acceleration, limits.acceleration),
    ):
        for j in range(fourier.n_joints):
            if np.isfinite(upper[j]):
                scale = max(upper[j] - lower[j], 1e-9) if np.isfinite(lower[j]) else 1.0
                rows.append(-maps[:, j, :] / scale)
                offsets.append(np.full(t.size, upper[j] / scale))
            if np.isfinite(lower[j]):
                scale = max(upper[j] - lower[j], 1e-9) if np.isfinite(upper[j]) else 1.0
                rows.append(maps[:, j, :] / scale)
                offsets.append(np.full(t.size, -lower[j] / scale))
    if not rows:
        return np.zeros((0, fourier.size)), np.zeros(0)
    return np.vstack(rows), np.concatenate(offsets)


def _bounds(problem: LimbProblem) -> scipy.optimize.Bounds:
    """Box bounds on x that every feasible series meets roughly (they keep SLSQP's steps
    sane): q0 inside the range, each harmonic's coefficient within the velocity limit and
    within what one harmonic alone could swing inside the range."""
    f, limits = problem.fourier, problem.limits
    L = f.harmonics
    w = 2.0 * np.pi * f.frequency_hz * np.arange(2, L + 1)
    lo = np.empty((f.n_joints, f.per_joint))
    hi = np.empty_like(lo)
    for j in range(f.n_joints):
        half = 0.5 * (limits.upper[j] - limits.lower[j])
        cap = np.minimum(limits.velocity[j], 2.0 * w * half)  # 2×: harmonics may cancel
        cap = np.where(np.isfinite(cap), cap, 1e3)
        lo[j, 0], hi[j, 0] = limits.lower[j], limits.upper[j]
        lo[j, 1:L], hi[j, 1:L] = -cap, cap
        lo[j, L:], hi[j, L:] = -cap, cap
    return scipy.optimize.Bounds(lo.ravel(), hi.ravel())


def shrink_to_feasible(problem: LimbProblem, x: FloatArray, *, factor: float = 0.97,
                       steps: int = 200) -> tuple[FloatArray, float]:
    """x with its amplitudes scaled about the mean posture until the limits hold on the grids,
    and the scale applied (1: none). Position, velocity and acceleration shrink linearly; the
    torque shrinks towards the mean posture's gravity torque."""
    fourier = problem.fourier
    amplitude = np.arange(x.size) % fourier.per_joint != 0
    out, scale = np.array(x, dtype=np.float64, copy=True), 1.0
    limits = problem.limits
    out[~amplitude] = np.clip(out[~amplitude], limits.lower, limits.upper)
    for _ in range(steps):
        if problem.excess(out, speed=False) <= _FEASIBLE:
            return out, scale
        out[amplitude] *= factor
        scale *= factor
    return out, scale


def optimize_limb(
    problem: LimbProblem,
    rng: np.random.Generator,
    *,
    starts: int = 4,
    time_budget_s: float = 25.0,
    max_iterations: int = 150,
    progress: Progress | None = None,
) -> tuple[FloatArray, LimbDesign]:
    """Run SLSQP from ``starts`` random feasible series within ``time_budget_s`` [s].

    Returns the best x and its :class:`LimbDesign` (series not yet checked on the output grid:
    :func:`legid.excitation.plan.design_excitation` does).
    """
    fourier, limits = problem.fourier, problem.limits
    half = np.where(np.isfinite(limits.upper - limits.lower),
                    0.5 * (limits.upper - limits.lower), np.inf)
    reach = np.minimum(_START_REACH * half, _MAX_START_REACH)
    clock0 = time.monotonic()
    deadline = clock0 + time_budget_s
    best_x: FloatArray | None = None
    best_x0 = np.zeros(fourier.size)
    best_value, best_start = np.inf, np.inf
    iterations, run, stopped = 0, 0, False
    name = problem.regressor.limb.name
    bounds = _bounds(problem)
    for run in range(1, starts + 1):
        if problem.reversals is None:
            x0, _ = shrink_to_feasible(problem, random_start(fourier, limits.centre, reach, rng))
        else:
            problem.set_directions(rng.choice([-1.0, 1.0], size=fourier.n_joints))
            x0 = reversal_start(fourier, limits.centre, reach, problem.directions, rng)
            x0, _ = shrink_to_feasible(problem, problem.project(x0))
        start_value = problem.objective(x0)
        state: dict[str, Any] = {"iterations": 0, "last": time.monotonic(), "best": (np.inf, x0)}

        def callback(xk: FloatArray, _run: int = run, _state: dict[str, Any] = state) -> None:
            _state["iterations"] += 1
            value = problem.objective(xk)
            if value < _state["best"][0] and problem.excess(xk) <= _NEAR_FEASIBLE:
                _state["best"] = (value, np.array(xk, copy=True))
            now = time.monotonic()
            if progress is not None and now - _state["last"] > 2.0:
                _state["last"] = now
                progress(f"limb {name}: start {_run}/{starts}, iteration "
                         f"{int(_state['iterations'])}, criterion {value:.4g} "
                         f"({now - clock0:.0f} s)")
            if now > deadline:
                raise StopIteration

        x_run = x0
        for _attempt in range(_RESTARTS + 1):
            result = scipy.optimize.minimize(
                problem.objective, x_run, jac=problem.gradient, method="SLSQP",
                bounds=bounds, constraints=problem.constraints(), callback=callback,
                options={"maxiter": max_iterations, "ftol": 1e-7},
            )
            # SLSQP may leave the feasible set for good (a failed line search): go on from the
            # best nearly feasible iterate, if there is time.
            if result.status in (0, 9) or time.monotonic() > deadline:
                break
            x_run = state["best"][1]
        iterations += int(state["iterations"])
        for x in (np.asarray(result.x, dtype=np.float64), state["best"][1], x0):
            x, _ = shrink_to_feasible(problem, x)
            value = problem.objective(x)
            if (problem.excess(x, speed=False) <= _FEASIBLE
                    and problem.excess(x) <= _SPEED_TOLERANCE and value < best_value):
                best_x, best_value = x.copy(), value
                best_x0, best_start = x0.copy(), start_value
        if progress is not None:
            progress(f"limb {name}: start {run}/{starts} done: criterion {start_value:.4g} -> "
                     f"{best_value:.4g} (best so far; {time.monotonic() - clock0:.0f} s)")
        if time.monotonic() > deadline:
            stopped = run < starts or result.status != 0
            break
    if best_x is None:
        raise ModelError(
            f"limb {name}: no motion found within the joint limits (the rest posture's torque "
            f"exceeds {EFFORT_SHARE:.0%} of an effort limit, or the |q̈| bound is too tight for "
            f"the period and harmonics?); check the URDF's <limit> values, or raise "
            f"`max_acceleration`, `harmonics` or lower `base_frequency`"
        )
    design = LimbDesign(
        series=fourier.series(best_x), criterion_value=float(best_value),
        start=fourier.series(best_x0), start_value=float(best_start), starts=run,
        iterations=iterations,
        seconds=time.monotonic() - clock0, shrink=1.0, stopped_by_budget=stopped,
    )
    return best_x, design
