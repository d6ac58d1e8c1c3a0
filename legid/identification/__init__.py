"""Identification methods for one limb: direct, E-B, and both on the acceleration-free form.

Rows are accumulated per joint as streaming thin-QR factors (:class:`LimbAccumulator`); the
solvers work from that state only, so a long log never needs its full regressor stack. The
acceleration-free methods (``eb_accfree``, ``direct_accfree``) are the same solvers called on an
accumulator of acceleration-free rows with ``method="eb_accfree"`` / ``"direct_accfree"``.
See ``docs/methods.md``.
"""

from legid.identification.accumulator import LimbAccumulator
from legid.identification.direct import solve_direct
from legid.identification.eb import solve_eb, solve_link_of
from legid.identification.result import MethodResult, predict

__all__ = [
    "LimbAccumulator",
    "MethodResult",
    "predict",
    "solve_direct",
    "solve_eb",
    "solve_link_of",
]
