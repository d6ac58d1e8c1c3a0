"""Which rows the identification uses: per joint, the samples where that joint is moving.

At |q̇| ≈ 0 the Coulomb term f_c·sgn(q̇) is undefined: a real joint sticks, a simulated one with
an explicit sign chatters (the velocity flips sign every step and the acceleration jumps by
2·f_c/I each time). No differentiation filter can follow those jumps, and their error spreads over
the filter's support. So, as is usual in friction identification, joint s's torque equation (row
s of a sample) is left out where joint s is slower than ``min_speed``, together with ``margin``
samples on both sides (the filter's half-support): the selection is a mask (N, n), one column
per joint. Row s needs only joint s moving (its own sgn(q̇_s)); the other joints' reversals enter
it through their filtered accelerations, and :data:`CROSS_MARGIN_FRACTION` of their margin can be
left out around those too. See ``docs/methods.md``.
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

#: How strictly a joint's moving samples are chosen, strictest first: the joint moving with its
#: filter's half-support as margin around its slower samples (``"margin"``), with half, a
#: quarter, an eighth of it (``"margin/2"`` …), the joint moving (``"moving"``), every sample
#: (``"every"``). Each joint starts at the first and relaxes while fewer than
#: :data:`RELAX_BELOW` of the identification samples remain for it (see :func:`relaxed_level`).
SelectionLevel = Literal["margin", "margin/2", "margin/4", "margin/8", "moving", "every"]
SELECTION_LEVELS: Final[tuple[SelectionLevel, ...]] = (
    "margin", "margin/2", "margin/4", "margin/8", "moving", "every")
#: The share of the filter's half-support each level keeps as margin.
MARGIN_FRACTION: Final[dict[SelectionLevel, float]] = {
    "margin": 1.0, "margin/2": 0.5, "margin/4": 0.25, "margin/8": 0.125, "moving": 0.0,
    "every": 0.0}
#: Below this share of the identification samples the selection relaxes one level.
RELAX_BELOW: Final = 0.3
#: Row s also leaves out this share of joint k's margin around k's velocity reversals (k ≠ s),
#: where k's filtered acceleration, which row s contains, carries k's Coulomb jump. Measured on
#: realistic hangs of paper16, Go2-W and go1 (``docs/results.md`` §7): 0 measured best.
CROSS_MARGIN_FRACTION: Final = 0.0
#: One selection level per joint of a limb (a single level applies to every joint).
Levels = SelectionLevel | tuple[SelectionLevel, ...]
#: Sample counts, one per joint.
Counts = Sequence[int] | NDArray[np.int64]

__all__ = [
    "CROSS_MARGIN_FRACTION",
    "DEFAULT_MIN_SPEED",
    "MARGIN_FRACTION",
    "RELAX_BELOW",
    "SELECTION_LEVELS",
    "Counts",
    "Levels",
    "SelectionLevel",
    "describe_relaxation",
    "inside_windows",
    "joint_levels",
    "moving_samples",
    "relaxed_level",
    "relaxed_levels",
    "segments",
    "usable_samples",
    "window_rows",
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


def _reversals(dq: NDArray[np.float64]) -> BoolArray:
    """(N,) True where the velocity ``dq`` (N,) changes sign (at both samples of the change)."""
    flip = np.signbit(dq[1:]) != np.signbit(dq[:-1])
    out = np.zeros(dq.shape[0], dtype=bool)
    out[1:] |= flip
    out[:-1] |= flip
    return out


def moving_samples(dq: NDArray[np.float64], *, min_speed: float,
                   margin: int | Sequence[int], cross_margin: int | Sequence[int] = 0
                   ) -> BoolArray:
    """(N, n) True where joint s moves faster than ``min_speed`` [rad/s], ``margin[s]`` samples
    away from any of its slower samples, and ``cross_margin[k]`` samples away from any velocity
    reversal of every other joint k.

    Args:
        dq: (N, n) joint velocities [rad/s] (filtered).
        min_speed: threshold [rad/s]; 0 keeps every sample of every joint.
        margin: samples dropped on each side of a slow sample (≥ 0), one for every joint or
            (n,) each joint's own (its filter's half-support).
        cross_margin: samples of the other joints' rows dropped on each side of a joint's
            velocity reversal (≥ 0), one for every joint or (n,).
    """
    N, n = dq.shape
    if min_speed <= 0:
        return np.ones((N, n), dtype=bool)
    slow_joints = np.abs(dq) < min_speed
    margins = np.broadcast_to(np.asarray(margin, dtype=np.int64), (n,))
    cross = np.broadcast_to(np.asarray(cross_margin, dtype=np.int64), (n,))
    out = np.empty((N, n), dtype=bool)
    for c in range(n):
        out[:, c] = np.logical_not(_dilated(np.asarray(slow_joints[:, c]), int(margins[c])))
    if np.any(cross > 0):
        near = [_dilated(_reversals(dq[:, k]), int(cross[k])) if cross[k] > 0 else None
                for k in range(n)]
        for s in range(n):
            for k, k_near in enumerate(near):
                if k != s and k_near is not None:
                    out[:, s] &= np.logical_not(k_near)
    return out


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


def window_rows(moving: BoolArray, bounds: NDArray[np.intp]) -> BoolArray:
    """(M − 1, n) which acceleration-free rows of a span each joint may use: row r (the window's
    integral up to sample r + 1) of joint s when joint s moves (``moving`` (M, n)) at every
    sample from its window's start (``bounds``, as ``legid.regressors.window_boundaries``)."""
    M = moving.shape[0]
    r = np.arange(M - 1)
    start = np.asarray(bounds)[np.searchsorted(bounds, r, side="right") - 1]
    still = np.concatenate([np.zeros((1, moving.shape[1]), np.int64),
                            np.cumsum(~moving, axis=0)])
    return np.asarray((still[r + 2] - still[start]) == 0)


def joint_levels(level: Levels, n_joints: int) -> tuple[SelectionLevel, ...]:
    """One level per joint: ``level`` itself when it is a tuple, else repeated."""
    if isinstance(level, str):
        return (level,) * n_joints
    if len(level) != n_joints:
        raise ValueError(f"expected {n_joints} selection levels (one per joint), got "
                         f"{len(level)}")
    return tuple(level)


def usable_samples(
    signals: ConditionedSignals,
    columns: Sequence[int],
    *,
    limb: str,
    options: AnalysisOptions,
    rate_hz: float,
    level: Levels = "margin",
) -> BoolArray:
    """(L, n) the rows of ``signals`` that identification and validation may use for one limb,
    column s for joint ``columns[s]``: that joint moving (:func:`moving_samples`, with the share
    :data:`MARGIN_FRACTION` of its level of its filter's half-support at the analysis's
    ``rate_hz`` as margin, and :data:`CROSS_MARGIN_FRACTION` of that around the other joints'
    reversals; every sample at ``"every"``), inside the limb's ``options.sample_windows`` when
    it has some. ``level``: one for every joint, or one per joint."""
    levels = joint_levels(level, len(columns))
    support = [signals.joint_filter(c).support_s() * rate_hz for c in columns]
    out = np.ones((signals.t_s.shape[0], len(columns)), dtype=bool)
    dq = signals.dq[:, list(columns)]
    for group in dict.fromkeys(levels):
        joints = [s for s, lv in enumerate(levels) if lv == group]
        if group == "every" or options.min_speed <= 0:
            continue
        fraction = MARGIN_FRACTION[group]
        margin = [int(np.ceil(fraction * h)) for h in support]
        cross = [int(np.ceil(fraction * CROSS_MARGIN_FRACTION * h)) for h in support]
        mask = moving_samples(dq, min_speed=options.min_speed, margin=margin,
                              cross_margin=cross)
        out[:, joints] = mask[:, joints]
    if options.sample_windows is not None and limb in options.sample_windows:
        out &= inside_windows(signals.t_s, options.sample_windows[limb])[:, None]
    return out


def relaxed_level(kept: dict[SelectionLevel, int], n_identification: int) -> SelectionLevel:
    """The strictest level that keeps at least :data:`RELAX_BELOW` of the ``n_identification``
    samples (``kept``: level -> identification samples it keeps), else ``"every"``."""
    for level in SELECTION_LEVELS:
        if kept.get(level, 0) >= RELAX_BELOW * n_identification:
            return level
    return "every"


def relaxed_levels(kept: dict[SelectionLevel, Counts], n_identification: int
                   ) -> tuple[SelectionLevel, ...]:
    """Per joint, :func:`relaxed_level` of its own counts (``kept``: level -> (n,) the
    identification samples each joint keeps at it)."""
    n = len(kept["margin"])
    return tuple(relaxed_level({lv: int(c[s]) for lv, c in kept.items()}, n_identification)
                 for s in range(n))


def _what_level_keeps(level: SelectionLevel, share: float) -> str:
    if level.startswith("margin/"):
        return f"{level[len('margin'):].replace('/', '1/')} of the margin, {share:.0f}%"
    if level == "moving":
        return f"no margin, {share:.0f}% (samples next to its velocity reversals included)"
    return "every sample (Coulomb friction from the filtered velocity's sign, also at rest)"


def describe_relaxation(kept: dict[SelectionLevel, Counts], n_identification: int,
                        levels: Sequence[SelectionLevel], joints: Sequence[str], *,
                        min_speed: float, margin_s: float) -> str:
    """One line: per relaxed joint, what the strict selection kept and what its level keeps
    (``kept``: level -> (n,) identification samples per joint)."""
    n = max(1, n_identification)
    parts = [f"{joint} {100 * kept['margin'][s] / n:.0f}% -> "
             f"{_what_level_keeps(lv, 100 * kept[lv][s] / n)}"
             for s, (joint, lv) in enumerate(zip(joints, levels, strict=True)) if lv != "margin"]
    return (f"too few identification samples have the joint faster than {min_speed:g} rad/s, "
            f"{margin_s:.3g} s (the filter's half-support) away from its slower samples; "
            f"relaxed per joint (strict share -> kept): {'; '.join(parts)}. Give `min_speed` "
            "or `sample_windows` to choose the samples yourself")
