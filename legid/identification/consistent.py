"""``consistent``: physically consistent standard parameters, regularized towards a prior.

Fitted to the same rows as ``direct`` (its per-joint weights 1/σ_s and, when the accumulator
carries error Grams, its errors-in-variables correction; ``legid.identification.direct``), with
the base parameters x = K θ of standard parameters θ, so that the data term is direct's
``||A K θ − b||²``, reduced by one QR to ``||R θ − c||²`` (R (p, p)): the modeller never sees the
rows. The problem (``legid.identification.consistent_problem``)::

    minimize   ||R θ − c||² + λ Σ_k d(J_k(θ) ‖ J_k(θ₀)) + ρ ||f − f₀||²
    subject to J_k(θ) ⪰ ε J_k(θ₀) (every body),  f_v, f_c, i_a ≥ 0

with d the entropic (log-det) divergence of Lee, Wensing & Park (T-RO 2020) and θ₀ the prior
(the URDF's values). Every body of every estimate is physically consistent.

**The weight λ is chosen from the data**: the largest λ for which the base parameters stay
within one standard error of the least-regularized consistent fit θ(λ_min) (which equals
direct's estimate wherever that is itself consistent), RMS over the principal directions of
their confidence ellipsoid. With the data term D(θ) = ||Rθ − c||² (χ² units of the weighted
residuals, i.e. the iid metric of the base parameters) and n identifiable base parameters::

    D(θ(λ)) − D(θ(λ_min)) ≤ n·κ,   κ = median_i (σ_i / σ_iid,i)²,

σ_i direct's jackknife standard errors, σ_iid,i its iid ones (κ > 1: filtered residuals are
correlated). It is the trust-region view of Lee, Wensing & Park: θ(λ) is the body set closest
to the prior (in divergence) whose fit is worse than the best consistent one by at most n·κ,
and λ the constraint's multiplier. Unlike an RMS over the base parameters one by one, the
rule does not let the prior move one well-determined combination (one joint's torque) by many
standard errors while others stay; and D rises monotonically with λ, so the search is a
bisection. λ is searched from λ_max = 1e4·(rows) down by decades and refined by bisection in
log λ, every θ(λ) a Newton solve warm-started from the previous one (λ in χ² units; "rows" =
every joint's own rows). λ_min = 1e-6·(rows) is solved by the conic solver.

**Standard errors**: the delete-a-batch jackknife over the accumulator's batches, as for the
other methods (``legid.identification.uncertainty``), with λ and the weights fixed at their
full-data values; each replicate is the same problem on the replicate's rows, solved by Newton's
method from the full-data solution (it converges in a few steps: the objective is smooth and
strictly convex inside the constraints). The jackknife sees the noise of a regularized
estimate, not its bias (the pull of the prior), so the reported covariance is the mean-square-
error matrix ``Cov_jackknife + b bᵀ`` with the bias estimated by the shift from the
least-regularized fit, ``b = K (θ̂ − θ(λ_min))`` (for θ: its part in the row space of K).
Base parameters that the data cannot determine are fixed by the prior: their errors say
nothing about the prior's own error, and a warning names them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from legid.base_parameters import BaseParameters
from legid.errors import IdentificationError
from legid.identification.accumulator import LimbAccumulator
from legid.identification.common import check_names, joint_rss, name_list
from legid.identification.consistent_problem import ConvexProgram, StandardLayout
from legid.identification.direct import (
    WeightedRows,
    corrected_system,
    solve_direct,
    stacked_system,
    weighted_rows,
)
from legid.identification.pseudo_inertia import (
    BodyConsistency,
    check_body,
    from_pseudo_inertia,
    pseudo_inertia,
)
from legid.identification.result import MethodResult
from legid.identification.standard import StandardEstimate, WeightChoice
from legid.identification.uncertainty import MIN_BATCHES, jackknife_covariance

FloatArray = NDArray[np.float64]

METHOD = "consistent"
#: Search range of λ, relative to the number of rows (joints × samples).
WEIGHT_RANGE = (1e-6, 1e4)
#: Shift of the base parameters the weight rule allows, in standard errors (module doc).
MAX_SHIFT = 1.0
RULE = "shift_bound"
_BISECTIONS = 6
#: A prior body whose smallest pseudo-inertia eigenvalue is below this fraction of the largest
#: is replaced by a nearby consistent body (see :func:`usable_prior`).
_PRIOR_MIN_RATIO = 1e-9


@dataclass(frozen=True)
class ConsistentResult:
    """The ``consistent`` estimate of one limb.

    Attributes:
        result: its base parameters K θ̂ with jackknife standard errors, as the other methods.
        standard_names: (p,) the standard parameter names (``BaseParameters.standard_names``).
        standard: (p,) θ̂, physically consistent [SI].
        standard_std_errors: (p,) jackknife standard errors of θ̂ (those the data cannot see
            come out ~0: they are the prior's).
        prior: (p,) θ₀ as used (bodies with an inconsistent prior replaced, see warnings).
        weight: the weight choice.
        bodies: the consistency checks of every body of θ̂.
    """

    result: MethodResult
    standard_names: tuple[str, ...]
    standard: FloatArray
    standard_std_errors: FloatArray
    prior: FloatArray
    weight: WeightChoice
    bodies: tuple[BodyConsistency, ...]

    @property
    def consistent(self) -> bool:
        """Every body physically consistent."""
        return all(b.consistent for b in self.bodies)

    def method_result(self) -> MethodResult:
        """:attr:`result` carrying its standard parameters (``MethodResult.standard``)."""
        standard = StandardEstimate(self.standard_names, self.standard,
                                    self.standard_std_errors, self.prior, self.weight,
                                    self.bodies)
        return dataclasses.replace(self.result, standard=standard)


def refit(acc: LimbAccumulator, base: BaseParameters, nominal: MethodResult, *,
          errors_in_variables: bool = True) -> MethodResult:
    """``nominal`` (a ``consistent`` result carrying its standard parameters) refitted to the
    rows of ``acc`` at the same weight λ and prior, by Newton's method from its θ̂: the
    first-order response of the estimate to a change of the rows (e.g. an IMU bias shift,
    ``legid.imu_bias``). Only ``estimates`` and ``fitted_parameters`` change.
    """
    standard = nominal.standard
    if standard is None:
        raise IdentificationError(f"{nominal.method}: the result carries no standard "
                                  "parameters to refit from")
    K = np.asarray(base.combination, dtype=np.float64)
    layout = StandardLayout.from_names(base.standard_names)
    rows = weighted_rows(acc, method=nominal.method, errors_in_variables=errors_in_variables)
    program = ConvexProgram(layout, standard.prior, *reduced_system(rows.A, rows.b, K))
    theta = program.newton(standard.values, standard.weight.weight)
    x = K @ theta
    return dataclasses.replace(nominal, estimates=x, fitted_parameters=x, standard=None)


def prior_parameters(names: tuple[str, ...], values: dict[str, float]) -> FloatArray:
    """(p,) θ₀ in the order ``names`` from a name -> value map (``RobotModel.standard_parameters``
    of the prior's model).

    Raises:
        IdentificationError: a name is missing from the prior.
    """
    missing = [n for n in names if n not in values]
    if missing:
        raise IdentificationError(
            f"the prior lacks {len(missing)} standard parameters (first: {', '.join(missing[:3])})"
            "; the prior URDF must have the analyzed robot's links and joints",
            parameters=tuple(missing),
        )
    return np.array([float(values[n]) for n in names])


def usable_prior(layout: StandardLayout, prior: FloatArray) -> tuple[FloatArray, list[str]]:
    """θ₀ with every body's pseudo-inertia positive definite, and a warning per replaced body.

    A body whose prior is not (strictly) consistent, e.g. a massless link, is replaced by J₀ + η·1
    with η = 1e-3 × the median largest eigenvalue of the consistent priors' J₀ (1e-6 if none).
    """
    out = np.array(prior, dtype=np.float64)
    J = pseudo_inertia(out[layout.inertial])
    eig = np.linalg.eigvalsh(J)
    good = eig[:, 0] > _PRIOR_MIN_RATIO * np.abs(eig[:, -1])
    eta = 1e-3 * float(np.median(eig[good, -1])) if good.any() else 1e-6
    warnings = []
    for k in np.flatnonzero(~good):
        out[layout.inertial[k]] = from_pseudo_inertia(J[k] + eta * np.eye(4))
        warnings.append(
            f"{METHOD}: the prior of body {layout.bodies[k]} is not physically consistent "
            f"(mass {J[k][3, 3]:.3g} kg, smallest pseudo-inertia eigenvalue {eig[k, 0]:.3g}); "
            f"regularized towards a consistent body {eta:.2g} away instead"
        )
    return out, warnings


def reduced_system(A: FloatArray, b: FloatArray, K: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(R (p, p), c (p,)) with ``||A K θ − b||² = ||R θ − c||² + const`` for every θ."""
    p = K.shape[1]
    factor = scipy.linalg.qr(np.hstack([A @ K, b[:, None]]), mode="r", check_finite=False)[0]
    if factor.shape[0] < p + 1:
        factor = np.vstack([factor, np.zeros((p + 1 - factor.shape[0], p + 1))])
    return np.ascontiguousarray(factor[:p, :p]), np.ascontiguousarray(factor[:p, p])


def shift_threshold(gram: FloatArray, sigma: FloatArray) -> float:
    """τ = n·κ (χ² units): the data-term rise of a shift of the n base parameters by one of
    their standard errors ``sigma`` (n,), RMS over the principal directions of the data's
    information matrix ``gram`` (n, n) (AᵀA of the weighted rows, whose inverse is the iid
    covariance); κ = median_i (σ_i / σ_iid,i)² calibrates the iid errors to ``sigma``
    (the residuals of filtered signals are correlated: κ > 1)."""
    iid = np.sqrt(np.clip(np.diag(np.linalg.pinv(gram, hermitian=True)), 0.0, None))
    ratio = (sigma / np.where(iid > 0, iid, np.inf)) ** 2
    return float(sigma.size * np.median(ratio))


def choose_weight(program: ConvexProgram, K: FloatArray, sigma: FloatArray, gram: FloatArray,
                  n_rows: int, theta_ref: FloatArray) -> tuple[WeightChoice, FloatArray]:
    """λ by the shift rule (module doc) and θ at that λ, given the least-regularized fit
    ``theta_ref`` (at λ_min), direct's standard errors ``sigma`` (n_b,) and the information
    matrix ``gram`` (n_b, n_b) of the weighted rows. Every θ(λ) is a Newton solve warm-started
    from the previous one: from the prior at λ_max down by decades, then bisection in log λ
    (the data term rises monotonically with λ)."""
    low, high = (r * max(n_rows, 1) for r in WEIGHT_RANGE)
    usable = np.flatnonzero(np.isfinite(sigma) & (sigma > 0))
    if not usable.size:
        return WeightChoice(low, 0.0, 0.0, ((low, 0.0),), "no_errors"), theta_ref
    threshold = MAX_SHIFT**2 * shift_threshold(gram[np.ix_(usable, usable)], sigma[usable])
    floor = float(np.sum((program.R @ theta_ref - program.c) ** 2))

    def shifts(theta: FloatArray) -> tuple[float, float]:
        rise = max(float(np.sum((program.R @ theta - program.c) ** 2)) - floor, 0.0)
        z = (K[usable] @ (theta - theta_ref)) / sigma[usable]
        return MAX_SHIFT * float(np.sqrt(rise / threshold)), float(np.max(np.abs(z)))

    path: list[tuple[float, float]] = []
    best = (low, theta_ref, 0.0, 0.0)
    failed: tuple[float, FloatArray] | None = None
    weight, theta = high, program.newton(program.prior, high)
    while weight > low * 1.0001:
        shift, worst = shifts(theta)
        path.append((weight, shift))
        if shift <= MAX_SHIFT:
            best = (weight, theta, shift, worst)
            break
        failed = (weight, theta)
        weight /= 10.0
        theta = program.newton(theta, weight)
    for _ in range(_BISECTIONS if failed is not None and best[0] > low else 0):
        assert failed is not None
        middle = float(np.sqrt(best[0] * failed[0]))
        theta = program.newton(best[1], middle)
        shift, worst = shifts(theta)
        path.append((middle, shift))
        if shift <= MAX_SHIFT:
            best = (middle, theta, shift, worst)
        else:
            failed = (middle, theta)
    weight, theta, shift, worst = best
    return WeightChoice(weight, shift, worst, tuple(path), RULE), theta


def solve_consistent(
    acc: LimbAccumulator,
    base: BaseParameters,
    prior: ArrayLike,
    *,
    reference: MethodResult | None = None,
    weight: float | None = None,
    errors_in_variables: bool = True,
    method: str = METHOD,
) -> ConsistentResult:
    """Physically consistent standard parameters of one limb, close to the data and the prior.

    Args:
        acc: the limb's accumulated inverse-dynamics rows (``direct``'s).
        base: its base parameters (``combination`` K maps θ to the accumulator's columns).
        prior: (p,) θ₀ in the order of ``base.standard_names`` (see :func:`prior_parameters`).
        reference: ``direct``'s result on ``acc`` (its standard errors set the weight);
            computed when None.
        weight: a fixed λ instead of the data's choice.
        errors_in_variables: apply direct's errors-in-variables correction (when ``acc`` has
            error Grams), as ``direct`` does.
        method: label of the result.
    Raises:
        IdentificationError: shapes do not match, or the conic solver fails.
    """
    labels = check_names(acc, base.names)
    K = np.asarray(base.combination, dtype=np.float64)
    layout = StandardLayout.from_names(base.standard_names)
    theta0 = np.asarray(prior, dtype=np.float64)
    if theta0.shape != (K.shape[1],) or not np.all(np.isfinite(theta0)):
        raise IdentificationError(
            f"expected a finite prior of {K.shape[1]} standard parameters, got shape "
            f"{theta0.shape}; pass prior_parameters(base.standard_names, ...)"
        )
    theta0, warnings = usable_prior(layout, theta0)
    if reference is None:
        reference = solve_direct(acc, labels, errors_in_variables=errors_in_variables)
    rows = weighted_rows(acc, method=method, errors_in_variables=errors_in_variables)
    warnings += list(rows.warnings)
    program = ConvexProgram(layout, theta0, *reduced_system(rows.A, rows.b, K))
    n_rows = int(acc.joint_rows.sum())
    theta_ref = program.solve(WEIGHT_RANGE[0] * max(n_rows, 1))
    if weight is None:
        choice, theta = choose_weight(program, K, reference.std_errors, rows.A.T @ rows.A,
                                      n_rows, theta_ref)
    else:
        if not weight >= 0:
            raise IdentificationError(f"the weight must be ≥ 0, got {weight}")
        theta = program.solve(weight)
        choice = WeightChoice(float(weight), float("nan"), float("nan"), (), "fixed")
    theta = program.newton(theta, choice.weight)
    high = WEIGHT_RANGE[1] * n_rows
    if choice.rule == RULE and choice.weight >= high * 0.999:
        warnings.append(
            f"{method}: even the largest weight ({choice.weight:.3g}) keeps the base parameters "
            "within their standard errors: the prior agrees with the data everywhere"
        )
    lost = np.flatnonzero(~reference.identifiable)
    if lost.size:
        warnings.append(
            f"{method}: {name_list(labels, lost)} not identifiable from these data: their "
            "values are the prior's (through the regularizer), not measured"
        )
    covariance_theta, n_batches = _jackknife(acc, rows, K, program, theta, choice.weight,
                                             warnings, method)
    # Mean-square-error matrices: the jackknife (the data's noise at fixed λ) plus the outer
    # product of the shift from the least-regularized fit, the regularization's bias estimate.
    bias = K @ (theta - theta_ref)
    covariance = K @ covariance_theta @ K.T + np.outer(bias, bias)
    bias_theta = np.linalg.pinv(K) @ bias
    covariance_theta = covariance_theta + np.outer(bias_theta, bias_theta)
    x = K @ theta
    bodies = tuple(check_body(theta[index], name)
                   for name, index in zip(layout.bodies, layout.inertial, strict=True))
    inconsistent = [b.name for b in bodies if not b.consistent]
    if inconsistent:  # the constraint J ⪰ εJ₀ makes this impossible short of a solver failure
        raise IdentificationError(
            f"{method}: the solution is not physically consistent for {', '.join(inconsistent)}"
            " (solver failure); report this log"
        )
    hessian = program.hessian(theta, choice.weight)
    scale = np.sqrt(np.clip(np.diag(hessian), 1e-300, None))
    iid_theta = _sandwich(hessian, program.R)
    result = MethodResult(
        method=method,
        names=labels,
        estimates=x,
        std_errors=np.sqrt(np.clip(np.diag(covariance), 0.0, None)),
        covariance=covariance,
        condition_numbers=reference.condition_numbers,
        residual_rms=np.sqrt(joint_rss(acc.triangular_factors(), x)
                             / np.maximum(acc.joint_rows, 1)),
        n_samples=acc.n_samples,
        identifiable=np.ones(len(labels), dtype=bool),
        warnings=tuple(warnings),
        solved_condition_numbers=(float(np.linalg.cond(hessian / np.outer(scale, scale))),),
        iid_std_errors=np.sqrt(np.clip(np.diag(K @ iid_theta @ K.T), 0.0, None)),
        steps=(labels,),
        fitted_parameters=x,
        n_batches=n_batches,
        batch_rows=acc.block_rows if n_batches else 0,
    )
    return ConsistentResult(
        result=result,
        standard_names=tuple(base.standard_names),
        standard=theta,
        standard_std_errors=np.sqrt(np.clip(np.diag(covariance_theta), 0.0, None)),
        prior=theta0,
        weight=choice,
        bodies=bodies,
    )


def _sandwich(hessian: FloatArray, R: FloatArray) -> FloatArray:
    """iid covariance of θ̂: H⁻¹ (4 RᵀR) H⁻¹ (unit-variance weighted residuals)."""
    H_inv = np.linalg.pinv(hessian, rcond=1e-14, hermitian=True)
    return np.asarray(H_inv @ (4.0 * R.T @ R) @ H_inv)


def _jackknife(
    acc: LimbAccumulator,
    rows: WeightedRows,
    K: FloatArray,
    program: ConvexProgram,
    theta: FloatArray,
    weight: float,
    warnings: list[str],
    method: str,
) -> tuple[FloatArray, int]:
    """(p, p) delete-a-batch jackknife covariance of θ̂, and the number of batches (0: iid)."""
    batches = acc.batch_factors()
    if batches.shape[0] < MIN_BATCHES:
        warnings.append(
            f"{method}: only {batches.shape[0]} batches of rows (fewer than {MIN_BATCHES}); "
            "standard errors assume independent residuals and are too small for filtered "
            "signals; record longer"
        )
        return _sandwich(program.hessian(theta, weight), program.R), 0

    def estimator(factors: FloatArray, error_gram: FloatArray | None = None) -> FloatArray:
        if error_gram is not None:
            try:
                A, b = corrected_system(factors, error_gram, rows.weights)
            except np.linalg.LinAlgError:
                A, b = stacked_system(factors, rows.weights)
        else:
            A, b = stacked_system(factors, rows.weights)
        R, c = reduced_system(A, b, K)
        return program.newton(theta, weight, R, c)

    return jackknife_covariance(batches, estimator, rows.error_grams), int(batches.shape[0])
