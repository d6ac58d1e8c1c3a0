"""Raw messages of a log, in batches whose payloads share one buffer.

Every source (MCAP file, rosbag2 folder, ROS 1 bag) yields the same things: channel descriptions,
then :class:`RawBatch` es of undecoded payloads, plus attachments and metadata records. A batch
holds index arrays into one ``uint8`` buffer (a decompressed MCAP chunk, say), so equal-length
payloads of a channel can be gathered into an ``(N, size)`` array without a Python object per
message.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["ChannelInfo", "LogSource", "RawBatch"]


@dataclass(frozen=True)
class ChannelInfo:
    """One topic's description.

    Attributes:
        topic: topic name.
        msgtype: ROS 2 style type name, e.g. ``sensor_msgs/msg/Imu``.
        encoding: message encoding (``cdr``, ``ros1``, ...).
        deserialize: payload bytes -> message object, or None when the encoding or schema is
            not one legid can decode (then ``problem`` says why).
        problem: why the channel cannot be decoded, or "".
    """

    topic: str
    msgtype: str
    encoding: str
    deserialize: Callable[[bytes], Any] | None = None
    problem: str = ""


@dataclass(frozen=True)
class RawBatch:
    """Messages whose payloads are slices of ``buffer``.

    Attributes:
        buffer: (B,) uint8 backing store.
        channel: (n,) channel ids.
        log_time: (n,) log times [ns].
        start, length: (n,) payload slices of ``buffer`` [bytes].
        sequence: (n,) publisher sequence numbers (0 when the log has none).
        publish_time: (n,) publish times [ns].
    """

    buffer: NDArray[np.uint8]
    channel: NDArray[np.int64]
    log_time: NDArray[np.int64]
    start: NDArray[np.int64]
    length: NDArray[np.int64]
    sequence: NDArray[np.int64]
    publish_time: NDArray[np.int64]

    def payload(self, i: int) -> bytes:
        """Message ``i``'s payload as bytes (for the per-message path)."""
        s = int(self.start[i])
        return self.buffer[s : s + int(self.length[i])].tobytes()

    def gather(self, rows: NDArray[np.int64], size: int) -> NDArray[np.uint8]:
        """(len(rows), size) uint8: the payloads ``rows``, all of length ``size``."""
        windows = np.lib.stride_tricks.sliding_window_view(self.buffer, size)
        return windows[self.start[rows]]


@dataclass
class LogSource:
    """What a reader produced from one log (filled as batches are consumed).

    Attributes:
        channels: channel id -> description.
        batches: an iterator of raw batches, consumed once.
        attachments: attachment name -> data.
        metadata: metadata record name -> string map.
        warnings: damage or oddities found while reading.
        damaged_attachments: names of attachments left out because they are damaged.
    """

    channels: dict[int, ChannelInfo]
    batches: Iterator[RawBatch]
    attachments: dict[str, bytes] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    damaged_attachments: set[str] = field(default_factory=set)


def batch_from_payloads(channel: list[int], log_time: list[int], payloads: list[bytes]) -> RawBatch:
    """Pack per-message payloads (a rosbags reader's output) into one batch."""
    lengths = np.fromiter((len(p) for p in payloads), dtype=np.int64, count=len(payloads))
    starts = np.zeros(len(payloads), dtype=np.int64)
    if len(payloads) > 1:
        np.cumsum(lengths[:-1], out=starts[1:])
    times = np.asarray(log_time, dtype=np.int64)
    return RawBatch(
        buffer=np.frombuffer(b"".join(payloads), dtype=np.uint8),
        channel=np.asarray(channel, dtype=np.int64),
        log_time=times,
        start=starts,
        length=lengths,
        sequence=np.zeros(len(payloads), dtype=np.int64),
        publish_time=times.copy(),
    )
