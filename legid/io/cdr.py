"""Vectorized little-endian ROS 2 CDR for fixed-layout messages.

A *fixed layout* is a message whose every string and sequence length is the same from one message
to the next (a ``JointState`` whose names do not change, an ``Imu``, a ``WrenchStamped``, a
one-transform ``TFMessage``). Its serialized form is then a constant byte template in which only
a few slots vary: the stamp and the float64 fields. Packing and unpacking N messages is then one
numpy operation on an ``(N, size)`` uint8 array instead of N Python objects.

Offsets are absolute within the payload (the 4-byte encapsulation header included); CDR alignment
is relative to the end of that header, as ROS 2 (Fast-CDR / rosbags) writes it.

Pure numpy: this module imports neither ``mcap`` nor ``rosbags`` and is shared by the reader
(:mod:`legid.io`) and the writer (:mod:`recorder.mcap_writer`).
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

CDR_LE_HEADER = b"\x00\x01\x00\x00"
"""Encapsulation header of little-endian plain CDR (``CDR_LE``)."""
_HEADER_SIZE = len(CDR_LE_HEADER)
_NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class Slot:
    """A run of ``count`` float64 values at byte ``offset`` of the payload."""

    offset: int
    count: int


@dataclass(frozen=True)
class FixedLayout:
    """The constant bytes of a fixed-layout message and where its variable values sit.

    Attributes:
        template: the serialized message with every variable value zero.
        slots: field name -> float64 slot.
        stamp_offset: byte offset of the ``builtin_interfaces/Time`` stamp (int32 sec, uint32
            nanosec), or None when the message has none.
    """

    template: bytes
    slots: Mapping[str, Slot]
    stamp_offset: int | None = _HEADER_SIZE
    _constant: NDArray[np.bool_] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        mask = np.ones(len(self.template), dtype=np.bool_)
        if self.stamp_offset is not None:
            mask[self.stamp_offset : self.stamp_offset + 8] = False
        for slot in self.slots.values():
            mask[slot.offset : slot.offset + 8 * slot.count] = False
        object.__setattr__(self, "_constant", mask)

    @property
    def size(self) -> int:
        """Payload length [bytes]."""
        return len(self.template)

    def pack(
        self, t_ns: NDArray[np.int64] | None, values: Mapping[str, NDArray[np.float64]]
    ) -> NDArray[np.uint8]:
        """Serialize N messages at once.

        Args:
            t_ns: (N,) stamps [ns] (ignored when the layout has no stamp).
            values: slot name -> (N, count) or (N,) float64 values; missing slots stay zero.

        Returns:
            (N, size) uint8, row i the CDR payload of message i.
        """
        n = _row_count(t_ns, values)
        out = np.empty((n, self.size), dtype=np.uint8)
        out[:] = np.frombuffer(self.template, dtype=np.uint8)
        if self.stamp_offset is not None and t_ns is not None:
            t = np.asarray(t_ns, dtype=np.int64)
            stamp = np.empty((n, 2), dtype="<u4")
            stamp[:, 0] = (t // _NS_PER_S).astype("<i4").view("<u4")
            stamp[:, 1] = t % _NS_PER_S
            start = self.stamp_offset
            out[:, start : start + 8] = stamp.view(np.uint8).reshape(n, 8)
        for name, array in values.items():
            slot = self.slots[name]
            data = np.ascontiguousarray(np.asarray(array, dtype="<f8").reshape(n, slot.count))
            out[:, slot.offset : slot.offset + 8 * slot.count] = data.view(np.uint8)
        return out

    def matches(self, payloads: NDArray[np.uint8]) -> NDArray[np.bool_]:
        """(N,) True where a row of ``payloads`` (N, size) has this layout's constant bytes."""
        template = np.frombuffer(self.template, dtype=np.uint8)
        return np.asarray((payloads[:, self._constant] == template[self._constant]).all(axis=1))

    def unpack_stamps(self, payloads: NDArray[np.uint8]) -> NDArray[np.int64]:
        """(N,) stamps [ns] of ``payloads`` (N, size)."""
        if self.stamp_offset is None:
            raise ValueError("this layout has no stamp")
        start = self.stamp_offset
        raw = np.ascontiguousarray(payloads[:, start : start + 8]).view("<i4")
        sec = raw[:, 0].astype(np.int64)
        nsec = raw[:, 1].view("<u4").astype(np.int64)
        return sec * _NS_PER_S + nsec

    def unpack(self, payloads: NDArray[np.uint8], name: str) -> NDArray[np.float64]:
        """(N, count) float64 values of slot ``name`` from ``payloads`` (N, size)."""
        slot = self.slots[name]
        raw = np.ascontiguousarray(payloads[:, slot.offset : slot.offset + 8 * slot.count])
        return raw.view("<f8").astype(np.float64)


def _row_count(t_ns: NDArray[np.int64] | None, values: Mapping[str, NDArray[np.float64]]) -> int:
    if t_ns is not None:
        return len(t_ns)
    for array in values.values():
        return len(array)
    raise ValueError("pack() needs stamps or at least one value array")


class LayoutBuilder:
    """Writes a CDR template field by field, recording the float64 slots.

    Call the methods in the order of the message definition, then :meth:`build`.
    """

    def __init__(self) -> None:
        self._buf = bytearray(CDR_LE_HEADER)
        self._slots: dict[str, Slot] = {}
        self._stamp_offset: int | None = None

    def _align(self, size: int) -> None:
        self._buf += b"\x00" * ((-(len(self._buf) - _HEADER_SIZE)) % size)

    def stamp(self) -> LayoutBuilder:
        """The message's ``builtin_interfaces/Time`` stamp (one per layout)."""
        if self._stamp_offset is not None:
            raise ValueError("a fixed layout has one stamp")
        self._align(4)
        self._stamp_offset = len(self._buf)
        self._buf += b"\x00" * 8
        return self

    def header(self, frame_id: str) -> LayoutBuilder:
        """``std_msgs/Header``: the stamp and a constant ``frame_id``."""
        return self.stamp().string(frame_id)

    def uint32(self, value: int) -> LayoutBuilder:
        """A constant uint32 (e.g. a sequence length)."""
        self._align(4)
        self._buf += struct.pack("<I", value)
        return self

    def string(self, value: str) -> LayoutBuilder:
        """A constant string: uint32 length (with the terminating NUL), bytes, NUL."""
        data = value.encode("utf-8")
        self.uint32(len(data) + 1)
        self._buf += data + b"\x00"
        return self

    def strings(self, values: Sequence[str]) -> LayoutBuilder:
        """A constant ``string[]``."""
        self.uint32(len(values))
        for value in values:
            self.string(value)
        return self

    def float64s(self, name: str, count: int) -> LayoutBuilder:
        """A fixed-size ``float64[count]`` (or ``count`` consecutive float64 members) slot."""
        if count:
            self._align(8)
        self._slots[name] = Slot(len(self._buf), count)
        self._buf += b"\x00" * (8 * count)
        return self

    def float64_sequence(self, name: str, count: int) -> LayoutBuilder:
        """A ``float64[]`` of ``count`` values: uint32 length, then the slot."""
        self.uint32(count)
        return self.float64s(name, count)

    def build(self) -> FixedLayout:
        """The finished layout."""
        return FixedLayout(bytes(self._buf), dict(self._slots), self._stamp_offset)


# Slot names of the message layouts below.
POSITION, VELOCITY, EFFORT = "position", "velocity", "effort"
ORIENTATION, ORIENTATION_COV = "orientation", "orientation_covariance"
ANGULAR_VELOCITY, ANGULAR_VELOCITY_COV = "angular_velocity", "angular_velocity_covariance"
LINEAR_ACCELERATION, LINEAR_ACCELERATION_COV = (
    "linear_acceleration",
    "linear_acceleration_covariance",
)
FORCE, TORQUE = "force", "torque"
TRANSLATION, ROTATION = "translation", "rotation"


def joint_state_layout(
    frame_id: str, names: Sequence[str], n_position: int, n_velocity: int, n_effort: int
) -> FixedLayout:
    """``sensor_msgs/msg/JointState`` with these names and array lengths."""
    return (
        LayoutBuilder()
        .header(frame_id)
        .strings(names)
        .float64_sequence(POSITION, n_position)
        .float64_sequence(VELOCITY, n_velocity)
        .float64_sequence(EFFORT, n_effort)
        .build()
    )


def imu_layout(frame_id: str) -> FixedLayout:
    """``sensor_msgs/msg/Imu``: quaternion xyzw, gyro, specific force and their covariances."""
    return (
        LayoutBuilder()
        .header(frame_id)
        .float64s(ORIENTATION, 4)
        .float64s(ORIENTATION_COV, 9)
        .float64s(ANGULAR_VELOCITY, 3)
        .float64s(ANGULAR_VELOCITY_COV, 9)
        .float64s(LINEAR_ACCELERATION, 3)
        .float64s(LINEAR_ACCELERATION_COV, 9)
        .build()
    )


def wrench_stamped_layout(frame_id: str) -> FixedLayout:
    """``geometry_msgs/msg/WrenchStamped``: force and torque."""
    return LayoutBuilder().header(frame_id).float64s(FORCE, 3).float64s(TORQUE, 3).build()


def tf_message_layout(parent_frame: str, child_frame: str) -> FixedLayout:
    """``tf2_msgs/msg/TFMessage`` holding one ``TransformStamped`` (translation, rotation xyzw)."""
    return (
        LayoutBuilder()
        .uint32(1)
        .header(parent_frame)
        .string(child_frame)
        .float64s(TRANSLATION, 3)
        .float64s(ROTATION, 4)
        .build()
    )
