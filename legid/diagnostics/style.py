"""Colours of the ``.rrd``'s series (the prediction colours are shared with the report)."""

from __future__ import annotations

RAW_COLOR = "#a0a0a0"
#: Filtered joint signals, by joint index within a limb (cycled for long limbs).
JOINT_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
                "#17becf") * 4
MEASURED_COLOR = "#f0f0f0"
AXIS_COLORS = ("#e15759", "#59a14f", "#4e79a7")  # x, y, z
SKELETON_COLOR = "#e6e6e6"


def rgb(hex_color: str) -> tuple[int, int, int]:
    """``"#rrggbb"`` -> (r, g, b), each 0–255."""
    value = int(hex_color.lstrip("#"), 16)
    return (value >> 16) & 255, (value >> 8) & 255, value & 255
