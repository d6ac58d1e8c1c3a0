"""Turn decoded groups into clean sample arrays: stamps, order, gaps, NaNs, joint merging.

Each function returns its result and appends what it noticed to a ``warnings`` list; it raises
a :class:`RecordingError` when what is left cannot be trusted.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from legid.errors import RecordingError, SchemaError
from legid.io import cdr
from legid.io.decode import Group
from legid.recording import JointSamples

__all__ = ["clean_stamps", "drop_nonfinite", "merge_joint_groups", "report_gaps"]

GAP_FACTOR = 1.5
"""A stamp step longer than this many nominal (median) periods counts as a gap."""
MAX_DROPPED_FRACTION = 0.1
"""Above this fraction of non-finite samples a stream is refused rather than thinned."""


def clean_stamps(topic: str, group: Group, warnings: list[str]) -> NDArray[np.int64]:
    """Row order that makes ``group``'s stamps strictly increasing.

    Header stamps are used; when every header stamp is 0 (an unstamped publisher) the log
    times are used instead, with a warning. Out-of-order stamps are sorted with a warning;
    repeated stamps are refused (two samples for one instant are ambiguous).
    """
    stamps = group.stamp_ns
    if len(stamps) and not stamps.any():
        warnings.append(f"{topic}: header stamps are all zero; using the log (receive) times")
        group.stamp_ns = stamps = group.log_time_ns
    order = np.arange(len(stamps), dtype=np.int64)
    if len(stamps) > 1 and np.any(np.diff(stamps) <= 0):
        order = np.argsort(stamps, kind="stable")
        sorted_stamps = stamps[order]
        repeated = np.flatnonzero(np.diff(sorted_stamps) == 0)
        if len(repeated):
            t = sorted_stamps[repeated[0]] * 1e-9
            raise RecordingError(
                f"{topic}: {len(repeated)} repeated stamps (first at t = {t:.9f} s); "
                "two samples for one instant are ambiguous: deduplicate the log first"
            )
        n_back = int(np.sum(np.diff(stamps) < 0))
        warnings.append(f"{topic}: {n_back} stamps go backwards; samples sorted by header stamp")
    return order


def report_gaps(topic: str, t_ns: NDArray[np.int64], warnings: list[str]) -> None:
    """Warn about steps longer than :data:`GAP_FACTOR` nominal periods (dropped messages)."""
    if len(t_ns) < 3:
        return
    dt = np.diff(t_ns)
    nominal = float(np.median(dt))
    gaps = np.flatnonzero(dt > GAP_FACTOR * nominal)
    if len(gaps) == 0:
        return
    missing = int(np.sum(np.round(dt[gaps] / nominal) - 1))
    worst = int(gaps[np.argmax(dt[gaps])])
    warnings.append(
        f"{topic}: {len(gaps)} gaps (about {missing} messages missing at a nominal "
        f"{nominal * 1e-6:.3g} ms period; longest {dt[worst] * 1e-6:.3g} ms at "
        f"t = {(t_ns[worst] - t_ns[0]) * 1e-9:.3f} s from the start)"
    )


def drop_nonfinite(
    topic: str,
    columns: dict[str, NDArray[np.float64] | None],
    required: Sequence[str],
    warnings: list[str],
) -> tuple[dict[str, NDArray[np.float64] | None], NDArray[np.bool_]]:
    """Remove rows with NaN/inf; an optional field entirely non-finite becomes None.

    Args:
        columns: field -> (N, k) array or None.
        required: fields that must be finite (refused when entirely non-finite).

    Returns:
        the cleaned fields and the (N,) mask of the rows kept.
    """
    out = dict(columns)
    for name, array in columns.items():
        if array is None or array.size == 0 or name in required:
            continue
        if not np.isfinite(array).any():
            warnings.append(f"{topic}: {name} is entirely NaN/inf; treated as absent")
            out[name] = None
    n = next(len(a) for a in out.values() if a is not None)
    keep = np.ones(n, dtype=np.bool_)
    for name, array in out.items():
        if array is None or array.size == 0:
            continue
        finite = np.isfinite(array).all(axis=1)
        if name in required and not finite.any():
            raise RecordingError(f"{topic}: {name} is entirely NaN/inf; nothing usable")
        keep &= finite
    dropped = int(n - keep.sum())
    if dropped:
        if dropped > MAX_DROPPED_FRACTION * n:
            raise RecordingError(
                f"{topic}: {dropped} of {n} samples hold NaN/inf (more than "
                f"{MAX_DROPPED_FRACTION:.0%}); fix the log or the publisher"
            )
        warnings.append(f"{topic}: {dropped} of {n} samples hold NaN/inf and were dropped")
        out = {k: (None if a is None else a[keep]) for k, a in out.items()}
    return out, keep


def joint_group_samples(topic: str, group: Group, warnings: list[str]) -> JointSamples:
    """One JointState group (fixed names) as clean, strictly increasing samples."""
    names, n_pos, n_vel, n_eff = group.key
    width = len(names)
    if n_pos != width:
        raise SchemaError(
            f"{topic}: {width} joint names but {n_pos} positions per message; "
            "expected one position per name"
        )
    order = clean_stamps(topic, group, warnings)
    t = group.stamp_ns[order]
    fields: dict[str, NDArray[np.float64] | None] = {
        cdr.POSITION: group.values[cdr.POSITION][order],
        cdr.VELOCITY: group.values[cdr.VELOCITY][order] if n_vel == width else None,
        cdr.EFFORT: group.values[cdr.EFFORT][order] if n_eff == width else None,
    }
    for name, n in ((cdr.VELOCITY, n_vel), (cdr.EFFORT, n_eff)):
        if n not in (0, width):
            warnings.append(f"{topic}: {n} {name} values for {width} joints; {name} ignored")
    fields, keep = drop_nonfinite(topic, fields, (cdr.POSITION,), warnings)
    t = t[keep]
    report_gaps(topic, t, warnings)
    position = fields[cdr.POSITION]
    assert position is not None
    return JointSamples(t, tuple(names), position, fields[cdr.VELOCITY], fields[cdr.EFFORT])


def merge_joint_groups(
    parts: Sequence[tuple[str, JointSamples]], warnings: list[str]
) -> JointSamples:
    """Merge joint samples of several topics (or name sets) by name onto one clock.

    The clock is the part with the most samples. A part on other stamps is linearly
    interpolated onto it (with a warning); samples outside its time span are cut. A joint on two
    parts is refused as ambiguous.
    """
    if not parts:  # no joint topic asked for (an IMU-only log)
        empty = np.zeros((0, 0))
        return JointSamples(np.zeros(0, dtype=np.int64), (), empty, None, None)
    if len(parts) == 1:
        return parts[0][1]
    owner: dict[str, str] = {}
    for topic, part in parts:
        for name in part.names:
            if name in owner:
                raise SchemaError(
                    f"joint {name!r} is published on {owner[name]!r} and on {topic!r} "
                    "(or with two name sets); remap the joint topics to one source"
                )
            owner[name] = topic
    ref_topic, ref = max(parts, key=lambda p: len(p[1].t_ns))
    t = ref.t_ns
    lo = max(int(p.t_ns[0]) for _, p in parts)
    hi = min(int(p.t_ns[-1]) for _, p in parts)
    if lo > hi:
        raise RecordingError(
            "joint topics do not overlap in time: "
            + ", ".join(
                f"{topic} {p.t_ns[0] * 1e-9:.3f}-{p.t_ns[-1] * 1e-9:.3f} s" for topic, p in parts
            )
        )
    span = (t >= lo) & (t <= hi)
    if not span.all():
        warnings.append(
            f"joint topics overlap on {(hi - lo) * 1e-9:.3f} s only; "
            f"{int((~span).sum())} samples outside were cut"
        )
    t = t[span]
    names: list[str] = []
    cols: dict[str, list[NDArray[np.float64]] | None] = {
        "position": [],
        "velocity": [],
        "effort": [],
    }
    for topic, part in parts:
        same_clock = len(part.t_ns) == len(ref.t_ns) and np.array_equal(part.t_ns, ref.t_ns)
        if not same_clock:
            warnings.append(
                f"{topic}: stamps differ from {ref_topic}'s; joints linearly interpolated "
                f"onto {ref_topic}'s clock"
            )
        names.extend(part.names)
        for field_name in ("position", "velocity", "effort"):
            array = getattr(part, field_name)
            bucket = cols[field_name]
            if array is None or bucket is None:
                cols[field_name] = None
                continue
            if same_clock:
                bucket.append(array[span])
            else:
                bucket.append(
                    np.column_stack(
                        [np.interp(t, part.t_ns, array[:, j]) for j in range(array.shape[1])]
                    )
                )
    merged = {k: (None if v is None else np.hstack(v)) for k, v in cols.items()}
    position = merged["position"]
    assert position is not None
    return JointSamples(t, tuple(names), position, merged["velocity"], merged["effort"])
