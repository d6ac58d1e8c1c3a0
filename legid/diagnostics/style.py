"""Colours and widths of the ``.rrd``'s series (the prediction colours are shared with the
report). Every colour reads on the web viewer's light theme and the native viewer's dark one."""

from __future__ import annotations

#: Raw joint signals: grey, mostly transparent, thin, so the filtered curves stay readable.
RAW_COLOR = "#8c8c8c80"
#: Filtered joint signals, by joint index within a limb (cycled for long limbs).
JOINT_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
                "#17becf") * 4
#: The measured torque: dark grey, wider than the predictions drawn over it.
MEASURED_COLOR = "#4d4d4d"
MEASURED_WIDTH = 3.0
LINE_WIDTH = 1.5
RAW_WIDTH = 1.0
#: Filtered IMU (and contact) axes x, y, z, and the raw IMU's lighter, translucent tints.
AXIS_COLORS = ("#d62728", "#2ca02c", "#1f4e9c")
RAW_AXIS_COLORS = ("#f2a0a0b0", "#9fd99fb0", "#9fb8e6b0")
SKELETON_COLOR = "#7f7f7f"


def rgb(hex_color: str) -> tuple[int, ...]:
    """``"#rrggbb"`` -> (r, g, b) or ``"#rrggbbaa"`` -> (r, g, b, a), each 0–255."""
    text = hex_color.lstrip("#")
    return tuple(int(text[i:i + 2], 16) for i in range(0, len(text), 2))
