"""An MCAP chunk's (or loose messages') records as one :class:`RawBatch`, without a Python
object per message; channels registered with their deserializers.

A chunk is located through its ``MessageIndex`` records when they tile it exactly (the 31-byte
message heads then read as one numpy array), else walked record by record. Every length is
checked against the decompressed chunk.
"""

from __future__ import annotations

import dataclasses
import struct
from typing import Any

import numpy as np
from mcap.records import Channel, Schema
from numpy.typing import NDArray
from rosbags.typesys import Stores, TypesysError, get_types_from_idl, get_types_from_msg
from rosbags.typesys import get_typestore as _get_typestore

from legid.io.mcap_records import (
    OP_CHANNEL,
    OP_MESSAGE,
    OP_SCHEMA,
    ChunkHead,
    Damage,
    Record,
    decompress,
    parse_channel,
    parse_schema,
)
from legid.io.raw import ChannelInfo, LogSource, RawBatch

__all__ = ["LooseMessages", "MessageIndex", "add_channel", "chunk_batch"]

_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time
_RECORD_HEAD = struct.Struct("<BQ")
_HEAD = 31  # opcode u8, length u64, channel_id u16, sequence u32, log_time u64, publish_time u64


class MessageIndex:
    """A MessageIndex record kept as bytes: channel_id u16, then (log_time, offset) u64 pairs."""

    def __init__(self, data: bytes) -> None:
        self.data = data

    def offsets(self) -> NDArray[np.int64]:
        """Message record offsets in the decompressed chunk (ValueError/struct.error if the
        record is malformed)."""
        (n_bytes,) = struct.unpack_from("<I", self.data, 2)
        pairs = np.frombuffer(self.data, dtype="<u8", count=n_bytes // 8, offset=6)
        return pairs[1::2].astype(np.int64)


def chunk_batch(
    head: ChunkHead,
    offset: int,
    indexes: list[MessageIndex],
    schemas: dict[int, Schema],
    source: LogSource,
) -> RawBatch:
    """The messages of the chunk at byte ``offset`` (:class:`Damage` if it is not intact)."""
    data = decompress(head, offset)
    if indexes:
        batch = _indexed_batch(data, indexes)
        if batch is not None:
            return batch
    return _scanned_batch(data, offset, schemas, source)


def _indexed_batch(data: bytes, indexes: list[MessageIndex]) -> RawBatch | None:
    """The chunk's messages located through its MessageIndex records, without a Python loop.

    Returns None (scan instead) unless the indexed message records tile the whole chunk, i.e.
    the chunk holds nothing else (no Schema/Channel record) and the index is complete.
    """
    try:
        offsets = np.unique(np.concatenate([ix.offsets() for ix in indexes]))
    except (struct.error, ValueError):
        return None
    buffer = np.frombuffer(data, dtype=np.uint8)
    if len(offsets) == 0 or offsets[0] != 0 or offsets[-1] + _HEAD > len(data):
        return None
    head = np.lib.stride_tricks.sliding_window_view(buffer, _HEAD)[offsets]
    length = np.ascontiguousarray(head[:, 1:9]).view("<u8")[:, 0]
    if np.any(length > len(data)):
        return None
    length = length.astype(np.int64)
    ends = offsets + 9 + length
    if (
        np.any(head[:, 0] != OP_MESSAGE)
        or np.any(length < 22)
        or np.any(ends[:-1] != offsets[1:])
        or ends[-1] != len(data)
    ):
        return None
    return RawBatch(
        buffer=buffer,
        channel=np.ascontiguousarray(head[:, 9:11]).view("<u2")[:, 0].astype(np.int64),
        log_time=np.ascontiguousarray(head[:, 15:23]).view("<u8")[:, 0].astype(np.int64),
        start=offsets + _HEAD,
        length=length - 22,
        sequence=np.ascontiguousarray(head[:, 11:15]).view("<u4")[:, 0].astype(np.int64),
        publish_time=np.ascontiguousarray(head[:, 23:31]).view("<u8")[:, 0].astype(np.int64),
    )


def _scanned_batch(
    data: bytes, offset: int, schemas: dict[int, Schema], source: LogSource
) -> RawBatch:
    """The chunk's records walked one by one (chunks with Schema/Channel records, no index)."""
    fields: list[tuple[int, int, int, int]] = []
    starts: list[int] = []
    lengths: list[int] = []
    unpack_record = _RECORD_HEAD.unpack_from
    unpack_message = _MESSAGE_HEAD.unpack_from
    pos, end = 0, len(data)
    while pos < end:
        if pos + 9 > end:
            raise Damage(offset, f"chunk record header cut at byte {pos} of {end}")
        opcode, length = unpack_record(data, pos)
        body = pos + 9
        if length > end - body:
            raise Damage(offset, f"chunk record of {length} bytes overruns the chunk ({end})")
        pos = body + length
        if opcode == OP_MESSAGE:
            if length < 22:
                raise Damage(offset, f"message record of {length} bytes in the chunk")
            fields.append(unpack_message(data, body))
            starts.append(body + 22)
            lengths.append(length - 22)
        elif opcode in (OP_SCHEMA, OP_CHANNEL):
            record = Record(offset, opcode, data[body:pos])
            if opcode == OP_SCHEMA:
                schema = parse_schema(record)
                schemas[schema.id] = schema
            else:
                add_channel(parse_channel(record), schemas, source)
    head = np.array(fields, dtype=np.int64).reshape(-1, 4)
    return RawBatch(
        buffer=np.frombuffer(data, dtype=np.uint8),
        channel=head[:, 0].copy(),
        log_time=head[:, 2].copy(),
        start=np.array(starts, dtype=np.int64),
        length=np.array(lengths, dtype=np.int64),
        sequence=head[:, 1].copy(),
        publish_time=head[:, 3].copy(),
    )


class LooseMessages:
    """Message records outside chunks, gathered into batches."""

    def __init__(self) -> None:
        self.heads: list[tuple[int, int, int, int]] = []
        self.payloads: list[bytes] = []

    def __len__(self) -> int:
        return len(self.heads)

    def add(self, record: Record) -> None:
        """Add a Message record (:class:`Damage` if it is too short to be one)."""
        if len(record.body) < 22:
            raise Damage(record.offset, f"message record of {len(record.body)} bytes")
        self.heads.append(_MESSAGE_HEAD.unpack_from(record.body, 0))
        self.payloads.append(record.body[22:])

    def batch(self) -> RawBatch:
        """The gathered messages as one batch; the gatherer is emptied."""
        head = np.array(self.heads, dtype=np.int64).reshape(-1, 4)
        lengths = np.fromiter((len(p) for p in self.payloads), dtype=np.int64,
                              count=len(self.payloads))
        starts = np.zeros(len(lengths), dtype=np.int64)
        np.cumsum(lengths[:-1], out=starts[1:])
        batch = RawBatch(
            buffer=np.frombuffer(b"".join(self.payloads), dtype=np.uint8),
            channel=head[:, 0].copy(),
            log_time=head[:, 2].copy(),
            start=starts,
            length=lengths,
            sequence=head[:, 1].copy(),
            publish_time=head[:, 3].copy(),
        )
        self.heads, self.payloads = [], []
        return batch


def add_channel(channel: Channel, schemas: dict[int, Schema], source: LogSource) -> None:
    """Register ``channel`` in ``source`` (once per id) with its deserializer or problem."""
    if channel.id in source.channels:
        return
    schema = schemas.get(channel.schema_id)
    msgtype = schema.name if schema is not None else ""
    if "/" in msgtype and "/msg/" not in msgtype and msgtype.count("/") == 1:
        msgtype = msgtype.replace("/", "/msg/")  # old rosbag2 schema names: pkg/Type
    info = ChannelInfo(topic=channel.topic, msgtype=msgtype, encoding=channel.message_encoding)
    source.channels[channel.id] = _with_deserializer(info, schema)


def _with_deserializer(info: ChannelInfo, schema: Schema | None) -> ChannelInfo:
    if info.encoding != "cdr":
        return _replace(info, problem=f"message encoding {info.encoding!r} (legid reads 'cdr')")
    if schema is None or schema.id == 0:
        return _replace(info, problem="no schema")
    text = bytes(schema.data).decode("utf-8", errors="replace")
    try:
        if schema.encoding == "ros2msg":
            types = get_types_from_msg(text, info.msgtype)
        elif schema.encoding == "ros2idl":
            types = get_types_from_idl(text)
        else:
            return _replace(info, problem=f"schema encoding {schema.encoding!r}")
        typestore = _get_typestore(Stores.EMPTY)
        typestore.register(types)
    except (TypesysError, ValueError) as err:
        return _replace(info, problem=f"schema of {info.msgtype!r} cannot be parsed ({err})")
    msgtype = info.msgtype

    def deserialize(raw: bytes) -> Any:
        return typestore.deserialize_cdr(raw, msgtype)

    return _replace(info, deserialize=deserialize)


def _replace(info: ChannelInfo, **changes: Any) -> ChannelInfo:
    return dataclasses.replace(info, **changes)
