"""Decode one channel's raw payloads into arrays: vectorized where the layout is fixed.

For each payload length seen on a channel, the first message is decoded with the channel's own
deserializer, its fixed layout (:mod:`legid.io.cdr`) is rebuilt from the decoded values and
accepted only if re-serializing that message reproduces its bytes exactly. Every later payload
of that length whose constant bytes match the layout is then decoded by a numpy view; the others
(names that changed, a big-endian payload, a ROS 1 message...) go through the per-message path.
Results are grouped by *key* (a JointState's names, an IMU's frame...), in arrival order.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from legid.io import cdr
from legid.io.raw import ChannelInfo, RawBatch

__all__ = ["KINDS", "ChannelDecoder", "Group"]

_NS_PER_S = 1_000_000_000
_MAX_LAYOUTS = 8  # distinct payload lengths tried per channel before giving up on layouts

Values = dict[str, NDArray[np.float64]]
Row = tuple[Any, int, dict[str, Any]]  # (key, header stamp [ns], slot -> values)


class Kind(Protocol):
    """How one message type maps to slots."""

    slots: tuple[str, ...]

    def layout(self, msg: Any) -> tuple[Any, cdr.FixedLayout] | None: ...

    def rows(self, msg: Any) -> list[Row]: ...


def _stamp(header: Any) -> int:
    return int(header.stamp.sec) * _NS_PER_S + int(header.stamp.nanosec)


def _vec(v: Any) -> list[float]:
    return [v.x, v.y, v.z]


class _JointState:
    slots: tuple[str, ...] = (cdr.POSITION, cdr.VELOCITY, cdr.EFFORT)

    def _key(self, msg: Any) -> tuple[Any, ...]:
        return (tuple(msg.name), len(msg.position), len(msg.velocity), len(msg.effort))

    def layout(self, msg: Any) -> tuple[Any, cdr.FixedLayout] | None:
        key = self._key(msg)
        return key, cdr.joint_state_layout(msg.header.frame_id, *key)

    def rows(self, msg: Any) -> list[Row]:
        values = {
            cdr.POSITION: msg.position,
            cdr.VELOCITY: msg.velocity,
            cdr.EFFORT: msg.effort,
        }
        return [(self._key(msg), _stamp(msg.header), values)]


class _Imu:
    slots: tuple[str, ...] = (
        cdr.ORIENTATION,
        cdr.ORIENTATION_COV,
        cdr.ANGULAR_VELOCITY,
        cdr.LINEAR_ACCELERATION,
    )

    def layout(self, msg: Any) -> tuple[Any, cdr.FixedLayout] | None:
        return msg.header.frame_id, cdr.imu_layout(msg.header.frame_id)

    def rows(self, msg: Any) -> list[Row]:
        q = msg.orientation
        values = {
            cdr.ORIENTATION: [q.x, q.y, q.z, q.w],
            cdr.ORIENTATION_COV: msg.orientation_covariance,
            cdr.ANGULAR_VELOCITY: _vec(msg.angular_velocity),
            cdr.LINEAR_ACCELERATION: _vec(msg.linear_acceleration),
            # not kept, but needed to check the layout against the first message's bytes
            cdr.ANGULAR_VELOCITY_COV: msg.angular_velocity_covariance,
            cdr.LINEAR_ACCELERATION_COV: msg.linear_acceleration_covariance,
        }
        return [(msg.header.frame_id, _stamp(msg.header), values)]


class _Wrench:
    slots: tuple[str, ...] = (cdr.FORCE, cdr.TORQUE)

    def layout(self, msg: Any) -> tuple[Any, cdr.FixedLayout] | None:
        return msg.header.frame_id, cdr.wrench_stamped_layout(msg.header.frame_id)

    def rows(self, msg: Any) -> list[Row]:
        values = {cdr.FORCE: _vec(msg.wrench.force), cdr.TORQUE: _vec(msg.wrench.torque)}
        return [(msg.header.frame_id, _stamp(msg.header), values)]


class _Tf:
    slots: tuple[str, ...] = (cdr.TRANSLATION, cdr.ROTATION)

    def layout(self, msg: Any) -> tuple[Any, cdr.FixedLayout] | None:
        if len(msg.transforms) != 1:
            return None
        tf = msg.transforms[0]
        key = (tf.header.frame_id, tf.child_frame_id)
        return key, cdr.tf_message_layout(*key)

    def rows(self, msg: Any) -> list[Row]:
        out: list[Row] = []
        for tf in msg.transforms:
            r = tf.transform.rotation
            values = {
                cdr.TRANSLATION: _vec(tf.transform.translation),
                cdr.ROTATION: [r.x, r.y, r.z, r.w],
            }
            out.append(((tf.header.frame_id, tf.child_frame_id), _stamp(tf.header), values))
        return out


KINDS: dict[str, Kind] = {
    "sensor_msgs/msg/JointState": _JointState(),
    "sensor_msgs/msg/Imu": _Imu(),
    "geometry_msgs/msg/WrenchStamped": _Wrench(),
    "tf2_msgs/msg/TFMessage": _Tf(),
}


@dataclass
class Group:
    """Decoded rows sharing one key, in arrival order after :meth:`ChannelDecoder.finish`.

    Attributes:
        key: the kind's key (names and lengths, frame id, (parent, child)).
        stamp_ns: (N,) header stamps [ns]; log_time_ns: (N,) log times [ns].
        values: slot -> (N, count) float64.
    """

    key: Any
    stamp_ns: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    log_time_ns: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    values: Values = field(default_factory=dict)
    _parts: list[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], Values]] = field(
        default_factory=list, repr=False
    )

    def __len__(self) -> int:
        return len(self.stamp_ns)


class ChannelDecoder:
    """Accumulates one channel's messages batch by batch into :class:`Group` s."""

    def __init__(self, info: ChannelInfo, kind: Kind) -> None:
        if info.deserialize is None:
            raise ValueError(f"channel {info.topic} has no deserializer: {info.problem}")
        self.info = info
        self.kind = kind
        self._deserialize: Callable[[bytes], Any] = info.deserialize
        self._layouts: dict[int, tuple[Any, cdr.FixedLayout] | None] = {}
        self._groups: dict[Any, Group] = {}
        self._seen = 0
        self.n_fallback = 0

    def _layout_for(self, batch: RawBatch, row: int) -> tuple[Any, cdr.FixedLayout] | None:
        size = int(batch.length[row])
        if size in self._layouts:
            return self._layouts[size]
        found = None
        if len(self._layouts) < _MAX_LAYOUTS:
            raw = batch.payload(row)
            msg = self._deserialize(raw)
            candidate = self.kind.layout(msg)
            if candidate is not None and candidate[1].size == size:
                layout = candidate[1]
                (_, stamp, values), *_ = self.kind.rows(msg)
                arrays = {
                    name: np.asarray(values[name], dtype=np.float64)[None, :]
                    for name in layout.slots
                }
                packed = layout.pack(np.array([stamp], dtype=np.int64), arrays)
                if packed.tobytes() == raw:
                    found = candidate
        self._layouts[size] = found
        return found

    def add(self, batch: RawBatch, rows: NDArray[np.int64]) -> None:
        """Decode the messages ``rows`` of ``batch`` (all on this channel)."""
        order = self._seen + np.arange(len(rows), dtype=np.int64)
        self._seen += len(rows)
        lengths = batch.length[rows]
        fallback: list[NDArray[np.int64]] = []
        for size in np.unique(lengths):
            pick = np.flatnonzero(lengths == size)
            found = self._layout_for(batch, int(rows[pick[0]]))
            if found is None:
                fallback.append(pick)
                continue
            key, layout = found
            payloads = batch.gather(rows[pick], int(size))
            ok = layout.matches(payloads)
            good = pick[ok]
            if len(good):
                payloads = payloads[ok]
                values = {name: layout.unpack(payloads, name) for name in self.kind.slots}
                self._append(
                    key,
                    order[good],
                    layout.unpack_stamps(payloads),
                    batch.log_time[rows[good]],
                    values,
                )
            if not ok.all():
                fallback.append(pick[~ok])
        if fallback:
            self._add_slow(batch, rows, order, np.sort(np.concatenate(fallback)))

    def _add_slow(
        self,
        batch: RawBatch,
        rows: NDArray[np.int64],
        order: NDArray[np.int64],
        pick: NDArray[np.int64],
    ) -> None:
        self.n_fallback += len(pick)
        collected: dict[Any, list[tuple[int, int, int, dict[str, Any]]]] = {}
        for p in pick.tolist():
            msg = self._deserialize(batch.payload(int(rows[p])))
            for key, stamp, values in self.kind.rows(msg):
                collected.setdefault(key, []).append(
                    (int(order[p]), stamp, int(batch.log_time[rows[p]]), values)
                )
        for key, items in collected.items():
            values = {
                name: np.array([np.asarray(v[name], dtype=np.float64) for *_, v in items])
                for name in self.kind.slots
            }
            values = {name: a.reshape(len(items), -1) for name, a in values.items()}
            self._append(
                key,
                np.array([i[0] for i in items], dtype=np.int64),
                np.array([i[1] for i in items], dtype=np.int64),
                np.array([i[2] for i in items], dtype=np.int64),
                values,
            )

    def _append(
        self,
        key: Any,
        order: NDArray[np.int64],
        stamp: NDArray[np.int64],
        log_time: NDArray[np.int64],
        values: Values,
    ) -> None:
        group = self._groups.get(key)
        if group is None:
            group = self._groups[key] = Group(key)
        group._parts.append((order, stamp, log_time, values))

    def finish(self) -> list[Group]:
        """The groups, each in arrival order, largest first.

        Each field is concatenated and its per-batch parts released before the next one, and
        reordered only when the batches did not arrive in order, so that the peak memory stays
        near the output's size instead of three times it.
        """
        for group in self._groups.values():
            parts = group._parts
            group._parts = []
            order = np.concatenate([p[0] for p in parts])
            in_order = bool(np.all(np.diff(order) > 0))
            sort = None if in_order else np.argsort(order, kind="stable")

            def gather(pieces: list[NDArray[Any]], sort: NDArray[np.intp] | None = sort) -> Any:
                whole = np.concatenate(pieces)
                return whole if sort is None else whole[sort]

            group.stamp_ns = gather([p[1] for p in parts])
            group.log_time_ns = gather([p[2] for p in parts])
            values: dict[str, NDArray[np.float64]] = {}
            for name in self.kind.slots:
                values[name] = gather([p[3][name] for p in parts])
                for p in parts:
                    del p[3][name]
            group.values = values
        groups, self._groups = self._groups, {}  # the caller owns them now
        return sorted(groups.values(), key=len, reverse=True)
