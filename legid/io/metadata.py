"""The log's ``legid`` and ``legid.truth`` metadata records, checked before anything uses them.

Metadata come from the log, i.e. from untrusted input, and they are optional: a value with the
wrong shape is dropped with a warning (the analysis then does what it does for a log without
it: limbs discovered from the URDF, no truth to compare with), never passed on to crash later.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping

from legid import schema

__all__ = ["checked_metadata", "checked_truth"]

_SHORT = 60  # characters of a bad value quoted in a warning


def _quoted(text: str) -> str:
    return repr(text if len(text) <= _SHORT else text[:_SHORT] + "…")


def _names(value: object) -> bool:
    return isinstance(value, str) and bool(value)


def _limbs(value: object) -> bool:
    return isinstance(value, dict) and bool(value) and all(
        _names(k) and isinstance(v, list) and v and all(_names(j) for j in v)
        for k, v in value.items()
    )


def _feet(value: object) -> bool:
    return isinstance(value, dict) and all(_names(k) and _names(v) for k, v in value.items())


def _friction_model(value: object) -> bool:
    return isinstance(value, list) and all(v in schema.JOINT_PARAMETER_SUFFIXES for v in value)


_JSON_KEYS = {
    schema.META_LIMBS: (_limbs, "a JSON object of joint-name lists",
                        "limbs are discovered from the URDF"),
    schema.META_FEET: (_feet, "a JSON object of link names", "feet are found from the URDF"),
    schema.META_FRICTION_MODEL: (_friction_model, "a JSON list of fv, fc, fo, ia",
                                 "the friction model is the analysis default"),
}


def checked_metadata(record: Mapping[str, str], warnings: list[str]) -> dict[str, str]:
    """The ``legid`` record without the JSON values that do not have their documented shape
    (``docs/log-contract.md``); each one dropped is a warning."""
    out = dict(record)
    for key, (valid, shape, consequence) in _JSON_KEYS.items():
        if key not in out:
            continue
        try:
            ok = valid(json.loads(out[key]))
        except (ValueError, TypeError):
            ok = False
        if not ok:
            warnings.append(
                f"metadata {schema.METADATA_NAME}.{key} = {_quoted(out[key])} is not {shape}; "
                f"ignored: {consequence}"
            )
            del out[key]
    return out


def checked_truth(
    record: Mapping[str, str] | None, warnings: list[str]
) -> dict[str, float] | None:
    """The true parameters of a ``legid.truth`` record, or None (with a warning when the record
    is there but is not a JSON object of finite numbers)."""
    if record is None or schema.TRUTH_PARAMETERS not in record:
        return None
    text = record[schema.TRUTH_PARAMETERS]
    try:
        values = json.loads(text)
        truth = {str(k): float(v) for k, v in values.items()}
    except (ValueError, TypeError, AttributeError):
        truth = None
    if truth is None or not all(math.isfinite(v) for v in truth.values()):
        warnings.append(
            f"metadata {schema.TRUTH_METADATA_NAME}.{schema.TRUTH_PARAMETERS} = {_quoted(text)} "
            "is not a JSON object of finite numbers; the truth is not used"
        )
        return None
    return truth
