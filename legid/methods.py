"""The identification methods, by name: which rows each needs and how it solves them.

Every method solves one limb's accumulated rows (:class:`~legid.identification.LimbAccumulator`)
of one form: the inverse-dynamics form H·δ = τ or the acceleration-free form K·δ = ∫τ dt
(``docs/methods.md``). A new method is one more entry of :data:`METHODS`. ``consistent`` fits
physically consistent standard parameters to ``direct``'s rows, regularized towards a prior
(:attr:`SolveContext.prior`); it uses ``direct``'s result when that was solved first.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from legid.base_parameters import BaseParameters
from legid.errors import IdentificationError
from legid.identification import LimbAccumulator, MethodResult, solve_direct, solve_eb
from legid.options import METHOD_NAMES, MethodName

Form = Literal["inverse_dynamics", "acceleration_free"]
#: Every row form, in the order rows are accumulated and solved.
FORMS: tuple[Form, ...] = ("inverse_dynamics", "acceleration_free")


@dataclass(frozen=True)
class SolveContext:
    """What a solver may use besides the rows and the base parameters.

    Attributes:
        corrected: apply the errors-in-variables correction where the accumulator holds error
            rows (methods without one ignore it).
        prior: (p,) standard parameters to regularize towards, in ``base.standard_names``
            order (``consistent``); None: none given.
        earlier: the methods already solved on the same rows (``direct`` before
            ``consistent``).
        nominal: a method's result on the measured rows, to refit at its settings instead of
            solving afresh (the IMU-bias shifted rows, ``legid.imu_bias``); None: solve.
        point_only: only the estimate is used (the IMU-bias re-runs and their reference): no
            jackknife.
    """

    corrected: bool = True
    prior: NDArray[np.float64] | None = None
    earlier: Mapping[MethodName, MethodResult] = field(default_factory=dict)
    nominal: Mapping[MethodName, MethodResult] | None = None
    point_only: bool = False


#: solve(accumulator, base parameters, context) -> result.
Solver = Callable[[LimbAccumulator, BaseParameters, SolveContext], MethodResult]


@dataclass(frozen=True)
class Method:
    """One identification method.

    Attributes:
        name: its name (``--methods``, the JSON).
        form: the rows it solves.
        solve: the solver.
        corrects_errors_in_variables: the solver uses ``SolveContext.corrected``.
    """

    name: MethodName
    form: Form
    solve: Solver
    corrects_errors_in_variables: bool = False


def _direct(name: MethodName) -> Solver:
    def solve(acc: LimbAccumulator, base: BaseParameters, context: SolveContext
              ) -> MethodResult:
        return solve_direct(acc, base.names, method=name, errors_in_variables=context.corrected,
                            jackknife=not context.point_only)
    return solve


def _eb(name: MethodName) -> Solver:
    def solve(acc: LimbAccumulator, base: BaseParameters, context: SolveContext
              ) -> MethodResult:
        return solve_eb(acc, base.names, base.link, method=name,
                        errors_in_variables=context.corrected, jackknife=not context.point_only)
    return solve


def _consistent(acc: LimbAccumulator, base: BaseParameters, context: SolveContext
                ) -> MethodResult:
    from legid.identification.consistent import refit, solve_consistent  # loads cvxpy

    if context.nominal is not None and "consistent" in context.nominal:
        return refit(acc, base, context.nominal["consistent"],
                     errors_in_variables=context.corrected)
    if context.prior is None:
        raise IdentificationError("consistent needs a prior (the URDF's standard parameters)")
    direct = context.earlier.get("direct")
    reference = direct if direct is not None and context.corrected else None
    return solve_consistent(acc, base, context.prior, reference=reference,
                            errors_in_variables=context.corrected).method_result()


#: Every method, in :data:`legid.options.METHOD_NAMES` order.
METHODS: Mapping[MethodName, Method] = {
    "direct": Method("direct", "inverse_dynamics", _direct("direct"),
                     corrects_errors_in_variables=True),
    "eb": Method("eb", "inverse_dynamics", _eb("eb"), corrects_errors_in_variables=True),
    "eb_accfree": Method("eb_accfree", "acceleration_free", _eb("eb_accfree")),
    "direct_accfree": Method("direct_accfree", "acceleration_free", _direct("direct_accfree")),
    "consistent": Method("consistent", "inverse_dynamics", _consistent,
                         corrects_errors_in_variables=True),
}
assert tuple(METHODS) == METHOD_NAMES


def forms(names: Iterable[MethodName]) -> tuple[Form, ...]:
    """The row forms the methods ``names`` need, in :data:`FORMS` order."""
    needed = {METHODS[n].form for n in names}
    return tuple(f for f in FORMS if f in needed)


def solve_all(names: Iterable[MethodName], form: Form, acc: LimbAccumulator,
              base: BaseParameters, context: SolveContext) -> dict[MethodName, MethodResult]:
    """The methods among ``names`` that solve rows of ``form``, solved on ``acc`` (in
    :data:`METHODS` order; each sees the ones before in ``SolveContext.earlier``)."""
    wanted = set(names)
    out: dict[MethodName, MethodResult] = {}
    for n, m in METHODS.items():
        if n in wanted and m.form == form:
            out[n] = m.solve(acc, base, dataclasses.replace(context, earlier=dict(out)))
    return out


__all__ = ["FORMS", "METHODS", "Form", "Method", "SolveContext", "Solver", "forms",
           "solve_all"]
