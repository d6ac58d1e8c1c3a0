"""Which samples the identification uses: those where every joint of the limb is moving.

At |q̇| ≈ 0 the Coulomb term f_c·sgn(q̇) is undefined: a real joint sticks, a simulated one with
an explicit sign chatters (the velocity flips sign every step and the acceleration jumps by
2·f_c/I each time). No differentiation filter can follow those jumps, and their error spreads over
the filter's support. So, as is usual in friction identification, samples where any joint of the
limb is slower than ``min_speed`` are left out, together with ``margin`` samples on both sides
(the filter's half-support). See ``docs/methods.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Final, Literal

import numpy as np
from numpy.typing import NDArray

from legid.options import DEFAULT_MIN_SPEED

if TYPE_CHECKING:
    from legid.options import AnalysisOptions
    from legid.signals import ConditionedSignals

BoolArray = NDArray[np.bool_]

#: How strictly the moving samples are chosen, strictest first: every joint moving with its
#: filter's half-support as margin around its slower samples (``"margin"``), with half, a
#: quarter, an eighth of it (``"margin/2"`` …), every joint moving (``"moving"``), every sample
#: (``"every"``). A limb starts at the first and relaxes while fewer
#: than :data:`RELAX_BELOW` of its identification samples remain (see :func:`relaxed_level`).
SelectionLevel = Literal["margin", "margin/2", "margin/4", "margin/8", "moving", "every"]
SELECTION_LEVELS: Final[tuple[SelectionLevel, ...]] = (
    "margin", "margin/2", "margin/4", "margin/8", "moving", "every")
#: The share of the filter's half-support each level keeps as margin.
MARGIN_FRACTION: Final[dict[SelectionLevel, float]] = {
    "margin": 1.0, "margin/2": 0.5, "margin/4": 0.25, "margin/8": 0.125, "moving": 0.0,
    "every": 0.0}
#: Below this share of the identification samples the selection relaxes one level.
RELAX_BELOW: Final = 0.3

__all__ = [
    "DEFAULT_MIN_SPEED",
    "MARGIN_FRACTION",
    "RELAX_BELOW",
    "SELECTION_LEVELS",
    "SelectionLevel",
    "describe_relaxation",
    "inside_windows",
    "moving_samples",
    "relaxed_level",
    "segments",
    "usable_samples",
    "windows_of",
]


def _dilated(slow: BoolArray, margin: int) -> BoolArray:
    """``slow`` (N,) dilated by ``margin`` samples, with a running count of slow samples."""
    if margin <= 0 or not slow.any():
        return slow
    counts = np.concatenate(([0], np.cumsum(slow)))
    n = slow.shape[0]
    lo = np.clip(np.arange(n) - margin, 0, n)
    hi = np.clip(np.arange(n) + margin + 1, 0, n)
    return np.asarray((counts[hi] - counts[lo]) > 0)


def moving_samples(dq: NDArray[np.float64], *, min_speed: float,
                   margin: int | Sequence[int]) -> BoolArray:
    """(N,) True where every joint moves faster than ``min_speed`` [rad/s], ``margin`` samples
    away from any of its slower samples.

    Args:
        dq: (N, n) joint velocities [rad/s] (filtered).
        min_speed: threshold [rad/s]; 0 keeps every sample.
        margin: samples dropped on each side of a slow sample (≥ 0), one for every joint or
            (n,) each joint's own (its filter's half-support).
    """
    if min_speed <= 0:
        return np.ones(dq.shape[0], dtype=bool)
    slow_joints = np.abs(dq) < min_speed
    margins = np.broadcast_to(np.asarray(margin, dtype=np.int64), (dq.shape[1],))
    if np.all(margins == margins[0]):
        return np.logical_not(_dilated(np.asarray(slow_joints.any(axis=1)), int(margins[0])))
    slow = np.zeros(dq.shape[0], dtype=bool)
    for c in range(dq.shape[1]):
        slow |= _dilated(np.asarray(slow_joints[:, c]), int(margins[c]))
    return np.logical_not(slow)


def segments(mask: BoolArray, *, min_length: int = 2) -> list[slice]:
    """Maximal runs of True in ``mask`` that are at least ``min_length`` long, as slices."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.diff(padded)
    starts = np.nonzero(edges == 1)[0]
    stops = np.nonzero(edges == -1)[0]
    pairs = zip(starts, stops, strict=True)
    return [slice(int(a), int(b)) for a, b in pairs if b - a >= min_length]


def inside_windows(
    t_s: NDArray[np.float64], windows: tuple[tuple[float, float], ...]
) -> BoolArray:
    """(N,) True where ``t_s`` [s] lies in one of the ``(start, stop)`` intervals [s]."""
    mask = np.zeros(t_s.shape[0], dtype=bool)
    for start, stop in windows:
        mask |= (t_s >= start) & (t_s <= stop)
    return mask


def windows_of(
    t_s: NDArray[np.float64], mask: BoolArray, *, shrink_s: float = 0.0, min_s: float = 0.0
) -> tuple[tuple[float, float], ...]:
    """The runs of True in ``mask`` as ``(start, stop)`` intervals [s] of ``t_s``, each shrunk
    by ``shrink_s`` at both ends and kept when at least ``min_s`` long."""
    out = []
    for run in segments(mask, min_length=1):
        start, stop = float(t_s[run.start]) + shrink_s, float(t_s[run.stop - 1]) - shrink_s
        if stop - start >= min_s:
            out.append((start, stop))
    return tuple(out)


def usable_samples(
    signals: ConditionedSignals,
    columns: Sequence[int],
    *,
    limb: str,
    options: AnalysisOptions,
    rate_hz: float,
    level: SelectionLevel = "margin",
) -> BoolArray:
    """(L,) the samples of ``signals`` that identification and validation may use for one limb:
    every joint of the limb (``columns``) moving (:func:`moving_samples`, with the share
    :data:`MARGIN_FRACTION` of the level of each joint's filter's half-support at the
    analysis's ``rate_hz`` as margin; every sample at ``"every"``), inside the limb's
    ``options.sample_windows`` when it has some."""
    margin = [int(np.ceil(MARGIN_FRACTION[level] * signals.joint_filter(c).support_s()
                          * rate_hz)) for c in columns]
    min_speed = 0.0 if level == "every" else options.min_speed
    usable = moving_samples(signals.dq[:, list(columns)], min_speed=min_speed, margin=margin)
    if options.sample_windows is not None and limb in options.sample_windows:
        usable &= inside_windows(signals.t_s, options.sample_windows[limb])
    return usable


def relaxed_level(kept: dict[SelectionLevel, int], n_identification: int) -> SelectionLevel:
    """The strictest level that keeps at least :data:`RELAX_BELOW` of the ``n_identification``
    samples (``kept``: level -> identification samples it keeps), else ``"every"``."""
    for level in SELECTION_LEVELS:
        if kept.get(level, 0) >= RELAX_BELOW * n_identification:
            return level
    return "every"


def describe_relaxation(kept: dict[SelectionLevel, int], n_identification: int,
                        level: SelectionLevel, *, min_speed: float, margin_s: float) -> str:
    """One line: what the strict selection kept and what the chosen ``level`` keeps."""
    n = max(1, n_identification)
    strict = (f"only {100 * kept.get('margin', 0) / n:.0f}% of the identification samples "
              f"have every joint faster than {min_speed:g} rad/s, {margin_s:.3g} s (the "
              "filter's half-support) away from slower samples")
    if level.startswith("margin/"):
        done = (f"the margin is cut to {level[len('margin'):].replace('/', '1/')} of it: "
                f"{100 * kept.get(level, 0) / n:.0f}% of the samples are used")
    elif level == "moving":
        done = (f"the margin is dropped: {100 * kept.get('moving', 0) / n:.0f}% of the samples "
                "are used (those next to a velocity reversal included)")
    else:
        done = (f"{100 * kept.get('moving', 0) / n:.0f}% without the margin; every sample is "
                "used (Coulomb friction taken from the filtered velocity's sign, also at rest)")
    return (f"{strict}; {done}. Give `min_speed` or `sample_windows` to choose the samples "
            "yourself")
