"""Every method on a limb's wide rows (``legid.accel_bias``): the accelerometer bias estimated,
or its σ propagated, without re-running the rows.

Per row form, from the wide accumulator Z of the measured motion:

1. ``direct`` with three nuisance columns linearized at the model's base parameters θ₀
   (:func:`solve_augmented`), then again at that first estimate θ₁ (one Gauss–Newton step; the
   bilinear term's remaining error is of order |b|·|θ₁ − θ| ≪ σ).
2. The choice (``accel_bias``): ``"on"`` every direction of b; ``"auto"`` the eigen-directions
   of b̂'s covariance with a standard error ≤ :data:`ESTIMATE_BELOW` × the log's σ_b;
   ``"off"`` none.
3. ``direct`` (either form): the augmented solve along the chosen directions, b's uncertainty
   and its correlation with θ in the jackknife covariance. The other methods (``eb``,
   ``eb_accfree``, ``consistent``) solve the rows with b̂ taken out, and their covariance gains
   the shifts of b̂ along its covariance's eigen-directions by their standard errors (first
   order, as ``legid.imu_bias``; the correlation of b̂'s error with theirs is left out).
4. Along the directions not estimated, σ_b shifts as before (``legid.imu_bias``).

The gyro re-runs of a moving body (``Variant`` with a gyro shift) repeat the same estimator on
their own wide rows.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from legid.accel_bias import BIAS_NAMES, BiasEstimate, WideColumns
from legid.base_parameters import BaseParameters
from legid.identification import LimbAccumulator, MethodResult, solve_direct
from legid.methods import METHODS, Form, SolveContext
from legid.options import AccelBiasMode, MethodName

FloatArray = NDArray[np.float64]

#: A direction of b is estimated (``accel_bias="auto"``) when the data give it a standard error
#: at most this fraction of its σ: then estimating it at least halves what the shift would add.
ESTIMATE_BELOW = 0.5
_DIRECT: dict[Form, MethodName] = {"inverse_dynamics": "direct",
                                   "acceleration_free": "direct_accfree"}


def solve_augmented(acc: LimbAccumulator, wide: WideColumns, base: BaseParameters,
                    theta: FloatArray, directions: FloatArray, *, form: Form,
                    corrected: bool, jackknife: bool, bias: FloatArray | None = None
                    ) -> MethodResult:
    """``direct`` (or ``direct_accfree``) on ``[W_b − Σ bias_k G_k | −Σ U_kj G_k θ]``: n_b + m
    parameters, the last m b's coordinates along ``directions`` U (3, m)."""
    U = np.asarray(directions).reshape(3, -1)
    names = (*base.names, *(BIAS_NAMES if U.shape[1] == 3 and np.allclose(U, np.eye(3))
                            else (f"accel_bias.u{j}" for j in range(U.shape[1]))))
    return solve_direct(acc.transformed(wide.augmented(theta, U, bias)), names,
                        method=_DIRECT[form], errors_in_variables=corrected,
                        jackknife=jackknife)


def base_part(result: MethodResult, n_b: int) -> MethodResult:
    """``result`` with the nuisance parameters left out (their covariance with θ marginalized)."""
    cov = result.covariance[:n_b, :n_b]
    return dataclasses.replace(
        result, names=result.names[:n_b], estimates=result.estimates[:n_b],
        std_errors=np.sqrt(np.diag(cov)), covariance=cov,
        identifiable=result.identifiable[:n_b], iid_std_errors=result.iid_std_errors[:n_b],
        fitted_parameters=result.fitted_parameters[:n_b],
        steps=tuple(tuple(n for n in step if not n.startswith("accel_bias"))
                    for step in result.steps))


@dataclass(frozen=True)
class BiasPlan:
    """One form's choice: b's directions estimated and the shifts along the others.

    Attributes:
        directions: (3, m) orthonormal directions of b estimated (m = 0: none).
        theta: (n_b,) the linearization point of the nuisance columns.
        shifts: (3,) offsets [m/s²] along the directions not estimated, by σ_b.
        augmented: ``direct``'s augmented result along ``directions`` (m > 0).
        estimate: what is reported.
    """

    directions: FloatArray
    theta: FloatArray
    shifts: tuple[FloatArray, ...]
    augmented: MethodResult | None
    estimate: BiasEstimate

    @property
    def value(self) -> FloatArray:
        """(3,) b̂ [m/s²]."""
        return self.estimate.value


def choose(acc: LimbAccumulator, wide: WideColumns, base: BaseParameters, theta0: FloatArray,
           *, form: Form, mode: AccelBiasMode, sigma: float | None, corrected: bool
           ) -> BiasPlan:
    """Steps 1–2 of the module's recipe on the wide accumulator of the measured motion."""
    n_b = len(base.names)
    has_sigma = sigma is not None and sigma > 0
    none = np.zeros((3, 0))
    if mode == "off":
        shifts = tuple(sigma * e for e in np.eye(3)) if has_sigma and sigma else ()
        return BiasPlan(none, theta0, shifts, None, BiasEstimate(
            mode, form, 0, np.zeros(3), np.zeros((3, 3)), sigma, np.full(3, np.nan),
            "`accel_bias='off'`: its σ propagated" if has_sigma else "`accel_bias='off'`"))
    first = solve_augmented(acc, wide, base, theta0, np.eye(3), form=form,
                            corrected=corrected, jackknife=False)
    theta1 = np.asarray(first.fitted_parameters[:n_b])
    full = solve_augmented(acc, wide, base, theta1, np.eye(3), form=form, corrected=corrected,
                           jackknife=True)
    C = full.covariance[n_b:, n_b:]
    if np.all(np.isfinite(C)) and bool(np.all(full.identifiable[n_b:])):
        lam, V = np.linalg.eigh(C)
        sd = np.sqrt(np.maximum(lam, 0.0))
    else:
        V, sd = np.eye(3), np.full(3, np.inf)
    if mode == "on":
        keep = np.isfinite(sd)
    else:
        keep = sd <= ESTIMATE_BELOW * sigma if has_sigma and sigma else np.zeros(3, dtype=bool)
    shifts = tuple(sigma * V[:, j] for j in np.flatnonzero(~keep)) if has_sigma and sigma else ()
    if keep.all():
        U, result = np.eye(3), full
    elif keep.any():
        U = V[:, keep]
        result = solve_augmented(acc, wide, base, theta1, U, form=form, corrected=corrected,
                                 jackknife=True)
    else:  # along the axes, as ``legid.imu_bias`` (no round-off in the directions)
        shifts = tuple(sigma * e for e in np.eye(3)) if has_sigma and sigma else ()
        return BiasPlan(none, theta1, shifts, None, BiasEstimate(
            mode, form, 0, np.zeros(3), np.zeros((3, 3)), sigma, sd,
            "not determined by the data: its σ propagated" if has_sigma
            else "not determined by the data"))
    coords = result.fitted_parameters[n_b:]
    value = U @ coords
    cov = U @ result.covariance[n_b:, n_b:] @ U.T
    reason = ("estimated" if keep.all() else
              f"estimated along {int(keep.sum())} of 3 directions, σ propagated along the rest")
    if mode == "on":
        reason = "`accel_bias='on'`: " + reason
    return BiasPlan(U, theta1, shifts, result, BiasEstimate(
        mode, form, int(keep.sum()), value, cov, sigma, sd, reason, U))


def _shifted_directions(plan: BiasPlan) -> list[FloatArray]:
    """Offsets of b̂ by one standard error along each eigen-direction of its covariance."""
    if plan.directions.shape[1] == 0:
        return []
    lam, V = np.linalg.eigh(plan.estimate.covariance)
    return [np.sqrt(max(float(lam[j]), 0.0)) * V[:, j] for j in range(3) if lam[j] > 0]


def solve_form(accs: list[LimbAccumulator], names: list[MethodName], wide: WideColumns,
               base: BaseParameters, plan: BiasPlan, *, corrected: bool,
               prior: FloatArray | None, earlier: Mapping[MethodName, MethodResult]
               ) -> dict[MethodName, MethodResult]:
    """Steps 3–4 for the methods ``names`` of one form: ``accs[0]`` the measured motion's wide
    accumulator, the others the gyro re-runs' (their estimator repeated, plain)."""
    n_b = len(base.names)
    U, b = plan.directions, plan.value
    estimated = U.shape[1] > 0
    nominal_acc = accs[0]
    results: dict[MethodName, MethodResult] = {}
    deltas: dict[MethodName, list[FloatArray]] = {}

    def run(acc: LimbAccumulator, name: MethodName, bias: FloatArray, *, corrected_: bool,
            point: bool, nominal: Mapping[MethodName, MethodResult] | None) -> FloatArray:
        method = METHODS[name]
        if method.name in _DIRECT.values() and estimated:
            r = solve_augmented(acc, wide, base, plan.theta, U, form=method.form,
                                corrected=corrected_, jackknife=False, bias=bias - b)
            return np.asarray(r.fitted_parameters[:n_b])
        context = SolveContext(corrected=corrected_, prior=prior, nominal=nominal,
                               point_only=point, earlier=dict(earlier) | results)
        out = method.solve(acc.transformed(wide.corrected(bias)), base, context)
        return np.asarray(out.fitted_parameters)

    for name in names:
        method = METHODS[name]
        if method.name in _DIRECT.values() and estimated:
            assert plan.augmented is not None
            results[name] = base_part(plan.augmented, n_b)
        else:
            context = SolveContext(corrected=True, prior=prior,
                                   earlier=dict(earlier) | results)
            results[name] = method.solve(nominal_acc.transformed(wide.corrected(b)), base,
                                         context)
    for name in names:
        d: list[FloatArray] = []
        offsets = [b - o for o in plan.shifts]  # f + σu: the bias taken out moves by −σu
        if not (METHODS[name].name in _DIRECT.values() and estimated):
            offsets += [b + o for o in _shifted_directions(plan)]
        if not offsets and len(accs) == 1:
            deltas[name] = d
            continue
        # The re-runs are plain, and so is their reference: the sensitivities of the corrected
        # and the plain estimate differ by O(E[ΔWᵀΔW] / WᵀW) (``solve_variants``).
        plain = run(nominal_acc, name, b, corrected_=False, point=True, nominal=results)
        for bias in offsets:
            d.append(run(nominal_acc, name, bias, corrected_=False, point=True,
                         nominal=results) - plain)
        if len(accs) > 1:
            for acc in accs[1:]:
                b_g = b
                if estimated and METHODS[name].name not in _DIRECT.values():
                    r = solve_augmented(acc, wide, base, plan.theta, U, form=METHODS[name].form,
                                        corrected=False, jackknife=False)
                    b_g = U @ r.fitted_parameters[n_b:]
                d.append(run(acc, name, b_g, corrected_=False, point=True,
                             nominal=results) - plain)
        deltas[name] = d
    out: dict[MethodName, MethodResult] = {}
    for name, result in results.items():
        if not deltas[name]:
            out[name] = result
            continue
        D = np.array(deltas[name])
        covariance = result.covariance + D.T @ D
        out[name] = dataclasses.replace(result, covariance=covariance,
                                        std_errors=np.sqrt(np.diag(covariance)))
    return out


__all__ = ["ESTIMATE_BELOW", "BiasPlan", "base_part", "choose", "solve_augmented",
           "solve_form"]
