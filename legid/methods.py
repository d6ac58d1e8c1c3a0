"""The identification methods, by name: which rows each needs and how it solves them.

Every method solves one limb's accumulated rows (:class:`~legid.identification.LimbAccumulator`)
of one form: the inverse-dynamics form H·δ = τ or the acceleration-free form K·δ = ∫τ dt
(``docs/methods.md``). A new method is one more entry of :data:`METHODS`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Literal

from legid.base_parameters import BaseParameters
from legid.identification import LimbAccumulator, MethodResult, solve_direct, solve_eb
from legid.options import METHOD_NAMES, MethodName

Form = Literal["inverse_dynamics", "acceleration_free"]
#: Every row form, in the order rows are accumulated and solved.
FORMS: tuple[Form, ...] = ("inverse_dynamics", "acceleration_free")
#: solve(accumulator, base parameters, correct errors in variables) -> result.
Solver = Callable[[LimbAccumulator, BaseParameters, bool], MethodResult]


@dataclass(frozen=True)
class Method:
    """One identification method.

    Attributes:
        name: its name (``--methods``, the JSON).
        form: the rows it solves.
        solve: the solver; its flag asks for the errors-in-variables correction where the
            accumulator holds error rows (methods without one ignore it).
        corrects_errors_in_variables: the solver uses the flag.
    """

    name: MethodName
    form: Form
    solve: Solver
    corrects_errors_in_variables: bool = False


def _direct(name: MethodName) -> Solver:
    def solve(acc: LimbAccumulator, base: BaseParameters, corrected: bool) -> MethodResult:
        return solve_direct(acc, base.names, method=name, errors_in_variables=corrected)
    return solve


def _eb(name: MethodName) -> Solver:
    def solve(acc: LimbAccumulator, base: BaseParameters, corrected: bool) -> MethodResult:
        return solve_eb(acc, base.names, base.link, method=name, errors_in_variables=corrected)
    return solve


#: Every method, in :data:`legid.options.METHOD_NAMES` order.
METHODS: Mapping[MethodName, Method] = {
    "direct": Method("direct", "inverse_dynamics", _direct("direct"),
                     corrects_errors_in_variables=True),
    "eb": Method("eb", "inverse_dynamics", _eb("eb"), corrects_errors_in_variables=True),
    "eb_accfree": Method("eb_accfree", "acceleration_free", _eb("eb_accfree")),
    "direct_accfree": Method("direct_accfree", "acceleration_free", _direct("direct_accfree")),
}
assert tuple(METHODS) == METHOD_NAMES


def forms(names: Iterable[MethodName]) -> tuple[Form, ...]:
    """The row forms the methods ``names`` need, in :data:`FORMS` order."""
    needed = {METHODS[n].form for n in names}
    return tuple(f for f in FORMS if f in needed)


def solve_all(names: Iterable[MethodName], form: Form, acc: LimbAccumulator,
              base: BaseParameters, *, corrected: bool) -> dict[MethodName, MethodResult]:
    """The methods among ``names`` that solve rows of ``form``, solved on ``acc`` (in
    :data:`METHODS` order)."""
    wanted = set(names)
    return {n: m.solve(acc, base, corrected) for n, m in METHODS.items()
            if n in wanted and m.form == form}


__all__ = ["FORMS", "METHODS", "Form", "Method", "Solver", "forms", "solve_all"]
