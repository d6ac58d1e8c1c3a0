"""Solving a limb's variants (``legid.variant_rows``): the measured motion's accumulators and
the IMU-bias re-runs', narrow (one accumulator per shift) or wide (``legid.accel_bias``: the
accelerometer's bias estimated or propagated from one wide accumulator, ``legid.bias_solve``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from legid.accel_bias import BiasEstimate, WideColumns
from legid.analysis import Setup
from legid.base_parameters import BaseParameters
from legid.bias_solve import choose, solve_form
from legid.identification import MethodResult
from legid.imu_bias import add_bias_covariance
from legid.limb_dynamics import LimbDynamics
from legid.methods import FORMS, METHODS, SolveContext, solve_all
from legid.options import METHOD_NAMES, AccelBiasMode, MethodName
from legid.variant_rows import Variant

FloatArray = NDArray[np.float64]


def _solve_variant(variant: Variant, methods: tuple[MethodName, ...], base: BaseParameters,
                   context: SolveContext) -> dict[MethodName, MethodResult]:
    out: dict[MethodName, MethodResult] = {}
    for form, acc in variant.accumulators.items():
        out.update(solve_all(methods, form, acc, base, context))
    return out


def solve_variants(variants: list[Variant], methods: tuple[MethodName, ...],
                   base: BaseParameters, *, errors_in_variables: bool,
                   prior: FloatArray | None = None) -> dict[MethodName, MethodResult]:
    """Every method's result from the accumulators of the measured motion (``variants[0]``),
    with the IMU-bias covariance from the shifted ones; ``prior`` (p,) is ``consistent``'s."""
    results = _solve_variant(variants[0], methods, base,
                             SolveContext(corrected=True, prior=prior))
    if len(variants) == 1:
        return results
    # The sensitivity of the corrected and of the plain direct estimate differ by
    # O(E[ΔWᵀΔW] / WᵀW) (< 2 % on a realistic log): the shifted runs are plain, and so is
    # their reference. ``consistent`` is refitted at its nominal weight (first order).
    reference = dict(results)
    if errors_in_variables:
        nominal = variants[0].accumulators
        context = SolveContext(corrected=False, prior=prior, nominal=results, point_only=True)
        for name in results:
            method = METHODS[name]
            if method.corrects_errors_in_variables:
                reference[name] = method.solve(nominal[method.form], base, context)
    shifted_context = SolveContext(corrected=True, prior=prior, nominal=results, point_only=True)
    shifted = [_solve_variant(v, methods, base, shifted_context) for v in variants[1:]]
    return add_bias_covariance(results, reference, shifted)


def limb_prior(setup: Setup, dynamics: LimbDynamics) -> FloatArray:
    """(p,) the limb's prior standard parameters (``Setup.prior``, else the model's URDF
    values), in ``dynamics.base.standard_names`` order."""
    from legid.identification.consistent import prior_parameters

    values = setup.prior if setup.prior is not None else setup.model.standard_parameters()
    return prior_parameters(tuple(dynamics.base.standard_names), dict(values))


def solve_wide(variants: list[Variant], methods: tuple[MethodName, ...], base: BaseParameters,
               wide: WideColumns, *, mode: AccelBiasMode, sigma: float | None,
               theta0: FloatArray, prior: FloatArray | None = None
               ) -> tuple[dict[MethodName, MethodResult], dict[str, BiasEstimate],
                          dict[MethodName, FloatArray]]:
    """Every method's result from wide accumulators (``variants[0]`` the measured motion, the
    others gyro re-runs), the accelerometer bias per form, and the b̂ [m/s²] (3,) each method's
    rows were corrected by (for its held-out predictions on the same log).

    Args:
        mode, sigma: ``accel_bias`` and the accelerometer's σ [m/s²] (None: not known).
        theta0: (n_b,) the model's base parameters, the first linearization point.
    """
    results: dict[MethodName, MethodResult] = {}
    estimates: dict[str, BiasEstimate] = {}
    used: dict[MethodName, FloatArray] = {}
    corrected = variants[0].accumulators and any(
        acc.has_errors for acc in variants[0].accumulators.values())
    for form in FORMS:
        if form not in variants[0].accumulators:
            continue
        names = [n for n in METHOD_NAMES if n in methods and METHODS[n].form == form]
        accs = [v.accumulators[form] for v in variants]
        plan = choose(accs[0], wide, base, theta0, form=form, mode=mode, sigma=sigma,
                      corrected=bool(corrected))
        estimates[form] = plan.estimate
        results.update(solve_form(accs, names, wide, base, plan, corrected=bool(corrected),
                                  prior=prior, earlier=results))
        used.update({n: plan.value for n in names})
    return {m: results[m] for m in METHOD_NAMES if m in results}, estimates, used


__all__ = ["limb_prior", "solve_variants", "solve_wide"]
