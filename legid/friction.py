"""The per-joint terms that extend a limb's parameter vector (paper Eq. 22, plus rotor inertia).

One vocabulary everywhere — the command line, the JSON, the log's metadata and the parameter
names (``"<joint>.fv"``): ``fv`` viscous f_v·q̇ [N·m·s/rad], ``fc`` Coulomb f_c·sgn(q̇) [N·m],
``fo`` offset f_o [N·m], ``ia`` rotor (reflected) inertia i_a·q̈ [kg·m²].

The default model is ``fv, fc`` with ``fo`` *chosen from the data* per limb
(:attr:`FrictionModel.choose_offset`, ``legid.friction_offset``): a torque sensor's offset is
common on real robots, absent from a simulator's logs. A list of terms fixes the model.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal, get_args

from legid.errors import OptionError

FrictionTerm = Literal["fv", "fc", "fo", "ia"]
#: Every term, in parameter order.
FRICTION_TERMS: tuple[FrictionTerm, ...] = get_args(FrictionTerm)
#: What each term is, for people.
TERM_MEANING: dict[FrictionTerm, str] = {
    "fv": "viscous", "fc": "Coulomb", "fo": "offset", "ia": "rotor inertia",
}


@dataclass(frozen=True)
class FrictionModel:
    """Which per-joint terms extend the parameter vector.

    Attributes:
        viscous: f_v q̇ [N·m·s/rad]; coulomb: f_c sgn(q̇) [N·m]; offset: f_o [N·m];
        armature: rotor (reflected) inertia i_a q̈ [kg·m²].
        choose_offset: without ``offset``, add it to a limb whose data show one
            (``legid.friction_offset``); the analysis' default. A model given by its terms
            (:meth:`from_terms`) has it False.
    """

    viscous: bool = True
    coulomb: bool = True
    offset: bool = False
    armature: bool = False
    choose_offset: bool = False

    @classmethod
    def default(cls) -> FrictionModel:
        """The analysis' default: ``fv, fc``, and ``fo`` where the data show an offset."""
        return cls(choose_offset=True)

    def with_offset(self) -> FrictionModel:
        """This model with ``fo`` (and nothing left to choose)."""
        return FrictionModel(self.viscous, self.coulomb, True, self.armature)

    def fixed(self) -> FrictionModel:
        """This model's terms, with nothing left to choose."""
        return FrictionModel(self.viscous, self.coulomb, self.offset, self.armature)

    @property
    def terms(self) -> tuple[FrictionTerm, ...]:
        """The enabled terms, in parameter order (a subset of ``fv, fc, fo, ia``)."""
        flags = (self.viscous, self.coulomb, self.offset, self.armature)
        return tuple(term for term, on in zip(FRICTION_TERMS, flags, strict=True) if on)

    @classmethod
    def from_terms(cls, terms: Iterable[str]) -> FrictionModel:
        """From terms such as ``["fv", "fc"]`` (the JSON's and the metadata's form).

        Raises:
            OptionError: an unknown term (option ``friction``).
        """
        wanted = {t.strip() for t in terms if t.strip()}
        unknown = sorted(wanted - set(FRICTION_TERMS))
        if unknown:
            raise OptionError(
                f"unknown friction term(s) {', '.join(unknown)}: expected any of "
                f"{', '.join(f'{t} ({TERM_MEANING[t]})' for t in FRICTION_TERMS)}",
                option="friction", value=",".join(sorted(wanted)),
            )
        return cls(*(t in wanted for t in FRICTION_TERMS))

    @classmethod
    def parse(cls, text: str) -> FrictionModel:
        """From comma-separated terms, e.g. ``"fv,fc,fo"`` (see :meth:`from_terms`)."""
        return cls.from_terms(text.split(","))


__all__ = ["FRICTION_TERMS", "TERM_MEANING", "FrictionModel", "FrictionTerm"]
