"""Plain-text tables that fit a width: key columns repeated, one flexible column clipped, the
other columns split into as many parts as the width needs.

Display only (``legid.terminal``); cells are plain strings, emphasis is applied after padding so
that ANSI codes never count as width.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: The flexible column is dropped from a part rather than shown narrower than this.
MIN_FLEXIBLE = 12
GAP = "  "
INDENT = "  "


@dataclass(frozen=True)
class Column:
    """One column: its header, its cells (one per row), right-aligned or not, and the rows whose
    cell is emphasized (bold on a colour terminal)."""

    header: str
    cells: list[str]
    right: bool = True
    emphasized: frozenset[int] = field(default_factory=frozenset)

    @property
    def width(self) -> int:
        return max([len(self.header), *(len(c) for c in self.cells)])


def clip(text: str, width: int) -> str:
    """``text`` cut to ``width`` characters, ending in "…" when cut."""
    return text if len(text) <= width else text[: max(width - 1, 0)] + "…"


def render(keys: list[Column], groups: list[Column], *, flexible: Column | None = None,
           width: int | None = None, bold: tuple[str, str] = ("", "")) -> list[str]:
    """The table's lines: each part is ``keys``, ``flexible`` (clipped to what is left) and as
    many of ``groups`` as fit ``width`` characters (None: one part, nothing clipped).

    ``keys`` are the columns every part repeats (e.g. the parameter's name); ``flexible`` comes
    after the first key column (e.g. the expression); ``bold`` is the (on, off) emphasis codes.
    """
    sep = len(GAP)
    key_width = len(INDENT) + sum(c.width for c in keys) + sep * (len(keys) - 1)
    parts: list[list[Column]] = []
    for column in groups:
        if width is not None and parts and (
                key_width + sum(c.width + sep for c in parts[-1]) + column.width + sep > width):
            parts.append([column])
        elif parts:
            parts[-1].append(column)
        else:
            parts.append([column])
    lines: list[str] = []
    for part in parts or [[]]:
        columns = list(keys)
        if flexible is not None:
            used = key_width + sum(c.width + sep for c in part) + sep
            room = flexible.width if width is None else min(flexible.width, width - used)
            if room >= MIN_FLEXIBLE:
                columns.insert(1, Column(clip(flexible.header, room),
                                         [clip(c, room) for c in flexible.cells], right=False))
        columns += part
        if lines:
            lines.append("")
        lines.extend(_lines(columns, bold))
    return lines


def _lines(columns: list[Column], bold: tuple[str, str]) -> list[str]:
    widths = [c.width for c in columns]

    def cell(column: Column, text: str, w: int, row: int | None) -> str:
        padded = text.rjust(w) if column.right else text.ljust(w)
        if row is not None and row in column.emphasized and bold[0]:
            return f"{bold[0]}{padded}{bold[1]}"
        return padded

    rows = len(columns[0].cells) if columns else 0
    out = [(INDENT + GAP.join(cell(c, c.header, w, None) for c, w in zip(columns, widths,
                                                                         strict=True))).rstrip()]
    for r in range(rows):
        out.append((INDENT + GAP.join(cell(c, c.cells[r], w, r)
                                      for c, w in zip(columns, widths, strict=True))).rstrip())
    return out


__all__ = ["Column", "clip", "render"]
