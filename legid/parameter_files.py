"""Base parameters identified on one log, applied to another (``legid-analyze --params``).

A ``legid-analyze --json`` file holds, per limb, the base parameters (name, expression, the
leading standard parameter each regroups onto) and every method's estimates. A base-parameter
set found on another log is applied through a standard vector consistent with it: each base
parameter's value on its leading standard parameter, every other standard parameter 0. That
reproduces ``W δ`` exactly for every direction the other log identified; directions only this
log excites (e.g. rotation-only terms of a hang identification used on a walk) contribute
nothing. Parameter identity comes from the file's structured fields (``leading``), never from
the expression text.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid.analysis import Analysis
from legid.errors import IdentificationError, OptionError
from legid.options import METHOD_NAMES, MethodName
from legid.text_input import read_json_file

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LimbParameters:
    """Identified base parameters of one limb, as another log's JSON gives them.

    Attributes:
        names: (n_b,) base-parameter names (``b01``...).
        values: (n_b,) estimates [SI]; 0 where the file has null.
        leading: (n_b,) the standard parameter that leads each base parameter.
    """

    names: tuple[str, ...]
    values: FloatArray
    leading: tuple[str, ...]

    def standard_vector(self, standard_names: tuple[str, ...]) -> FloatArray:
        """(p,) a standard parameter vector consistent with these base parameters.

        Raises:
            IdentificationError: a leading parameter is not one of ``standard_names`` (another
                robot, or another friction model).
        """
        index = {name: i for i, name in enumerate(standard_names)}
        out = np.zeros(len(standard_names))
        for name, lead, value in zip(self.names, self.leading, self.values, strict=True):
            if lead not in index:
                raise IdentificationError(
                    f"base parameter {name} leads with {lead!r}, not a parameter of this limb; "
                    "load parameters identified on the same robot with the same friction model"
                )
            out[index[lead]] = value
        return out


def load_parameters(
    json_path: str | os.PathLike[str], *, method: MethodName = "eb"
) -> dict[str, LimbParameters]:
    """Limb name -> base parameters of ``method`` from a ``legid-analyze --json`` file.

    Raises:
        OptionError: the file cannot be read, is not JSON, or is not a legid-analyze document
            with ``method`` (option ``params``).
    """
    def bad(what: str) -> OptionError:
        return OptionError(f"{json_path}: {what}; give a JSON document legid-analyze wrote",
                           option="params", value=str(json_path))

    # Refuses FIFOs (opening one blocks), folders, binary, non-UTF-8 and non-JSON files.
    document = read_json_file(json_path, option="params",
                              what="a JSON document legid-analyze wrote")
    limbs = document.get("limbs") if isinstance(document, dict) else None
    if not isinstance(limbs, dict) or not limbs:
        raise bad("has no 'limbs' object")
    out: dict[str, LimbParameters] = {}
    for limb, entry in limbs.items():
        methods = _field(entry, "methods", dict, bad, limb)
        if method not in methods:
            raise bad(f"limb {limb} has no method {method!r} (it has "
                      f"{', '.join(methods) or 'none'}); pick one of those")
        base = _field(entry, "base_parameters", list, bad, limb)
        estimates = _field(methods[method], "estimates", list, bad, limb)
        if len(estimates) != len(base):
            raise bad(f"limb {limb} has {len(base)} base parameters but {len(estimates)} "
                      f"{method} estimates")
        if not all(isinstance(b, dict) and isinstance(b.get("name"), str)
                   and isinstance(b.get("leading"), str) for b in base):
            raise bad(f"limb {limb}: a base parameter lacks its 'name' or 'leading' standard "
                      "parameter (files of legid before 0.1 have none: analyze the log again)")
        if not all(v is None or isinstance(v, int | float) for v in estimates):
            raise bad(f"limb {limb}: the {method} estimates are not numbers")
        out[str(limb)] = LimbParameters(
            names=tuple(str(b["name"]) for b in base),
            values=np.array([0.0 if v is None else float(v) for v in estimates]),
            leading=tuple(str(b["leading"]) for b in base),
        )
    return out


def methods_in(json_path: str | os.PathLike[str]) -> tuple[MethodName, ...]:
    """The methods every limb of a ``legid-analyze --json`` file has estimates of (in
    ``METHOD_NAMES`` order; empty when the file is not such a document)."""
    document = read_json_file(json_path, option="params",
                              what="a JSON document legid-analyze wrote")
    limbs = document.get("limbs") if isinstance(document, dict) else None
    if not isinstance(limbs, dict) or not limbs:
        return ()
    present = [set(e.get("methods", {})) if isinstance(e, dict)
               and isinstance(e.get("methods"), dict) else set() for e in limbs.values()]
    return tuple(m for m in METHOD_NAMES if all(m in p for p in present))


def _field(entry: Any, key: str, kind: type, bad: Any, limb: str) -> Any:
    value = entry.get(key) if isinstance(entry, dict) else None
    if not isinstance(value, kind):
        raise bad(f"limb {limb} has no {key!r} {kind.__name__}")
    return value


def parameters_from_analysis(
    analysis: Analysis, *, method: MethodName = "eb"
) -> dict[str, LimbParameters]:
    """Limb name -> ``method``'s base parameters of an analysis, as :func:`load_parameters`
    would read them back from its JSON (to apply one log's identification to another log).

    Raises:
        IdentificationError: the analysis ran no such method.
    """
    out: dict[str, LimbParameters] = {}
    for name, limb in analysis.limbs.items():
        outcome = limb.methods.get(method)
        if outcome is None:
            raise IdentificationError(
                f"limb {name}: the analysis ran no method {method!r}; pick one of "
                f"{', '.join(limb.methods)}"
            )
        base = limb.base
        out[name] = LimbParameters(
            names=base.names,
            values=np.asarray(outcome.result.fitted_parameters, dtype=np.float64),
            leading=tuple(base.standard_names[i] for i in base.independent),
        )
    return out


__all__ = ["LimbParameters", "load_parameters", "methods_in", "parameters_from_analysis"]
