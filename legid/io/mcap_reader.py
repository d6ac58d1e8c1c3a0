"""MCAP files: one sequential pass, chunk payloads scanned into :class:`RawBatch` es.

The ``mcap`` package walks the file's records (so every record kind, chunked or not, indexed or
not, is understood as the specification says); chunks are decompressed and scanned here, which
avoids one Python object per message. Every failure of the ``mcap`` package (``struct.error``,
``UnicodeDecodeError``, ``EndOfFile``...) is translated into a :class:`RecordingError`; a file
cut short keeps what was intact, with a warning.
"""

from __future__ import annotations

import dataclasses
import struct
import zlib
from collections.abc import Iterator
from io import BytesIO
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Footer,
    McapRecord,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import CRCValidationError, StreamReader
from numpy.typing import NDArray
from rosbags.typesys import Stores, TypesysError, get_types_from_idl, get_types_from_msg
from rosbags.typesys import get_typestore as _get_typestore

from legid.errors import RecordingError
from legid.io.raw import ChannelInfo, LogSource, RawBatch

__all__ = ["RawMessage", "iter_raw_messages", "open_mcap"]

MAGIC = b"\x89MCAP0\r\n"
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x03, 0x04, 0x05
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time
_RECORD_HEAD = struct.Struct("<BQ")
_LOOSE_BATCH = 4096  # messages outside chunks are batched this many at a time

# What the mcap package raises on damaged input besides its own McapError.
_DAMAGE = (McapError, CRCValidationError, struct.error, UnicodeDecodeError, ValueError, KeyError)

RawMessage = tuple[int, int, int, int, bytes]
"""(channel_id, sequence, log_time [ns], publish_time [ns], data)."""


class _StreamReader(StreamReader):
    """``mcap``'s sequential reader, skipping index records (legid reads in file order).

    Parsing a MessageIndex costs two Python calls per message; skipping the summary's indexes
    halves the time of a pass over a 1 kHz log.
    """

    def _read_record(self, opcode: int, length: int) -> McapRecord | None:
        if opcode == Opcode.MESSAGE_INDEX:
            return _RawIndex(self._stream.read(length))
        if opcode in _SKIPPED:
            self._stream.read(length)
            return None
        return super()._read_record(opcode, length)


class _RawIndex(McapRecord):
    """A MessageIndex record kept as bytes: channel_id u16, then (log_time, offset) u64 pairs."""

    def __init__(self, data: bytes) -> None:
        self.data = data

    def offsets(self) -> NDArray[np.int64]:
        (n_bytes,) = struct.unpack_from("<I", self.data, 2)
        pairs = np.frombuffer(self.data, dtype="<u8", count=n_bytes // 8, offset=6)
        return pairs[1::2].astype(np.int64)


_SKIPPED = frozenset(
    {
        Opcode.CHUNK_INDEX,
        Opcode.ATTACHMENT_INDEX,
        Opcode.METADATA_INDEX,
        Opcode.STATISTICS,
        Opcode.SUMMARY_OFFSET,
    }
)


def open_mcap(path: Path) -> LogSource:
    """Open an MCAP file; its batches are read lazily, in file order.

    Raises:
        RecordingError: the file is missing, empty, or not an MCAP file.
    """
    stream = _open_checked(path)
    source = LogSource(channels={}, batches=iter(()))
    source.batches = _batches(path, stream, source)
    return source


def iter_raw_messages(path: str | Path) -> Iterator[RawMessage]:
    """Every message record of an MCAP file, in file order, undecoded (for conformance checks).

    Raises:
        RecordingError: the file is missing, not an MCAP, or damaged.
    """
    source = open_mcap(Path(path))
    for batch in source.batches:
        for i in range(len(batch.channel)):
            yield (
                int(batch.channel[i]),
                int(batch.sequence[i]),
                int(batch.log_time[i]),
                int(batch.publish_time[i]),
                batch.payload(i),
            )


def _open_checked(path: Path) -> BinaryIO:
    try:
        stream = path.open("rb")
    except OSError as err:
        raise RecordingError(
            f"cannot open {path}: {err.strerror}; check the path", path=str(path)
        ) from err
    head = stream.read(len(MAGIC))
    if len(head) == 0:
        stream.close()
        raise RecordingError(f"{path} is empty (0 bytes); expected an MCAP log", path=str(path))
    if head != MAGIC:
        stream.close()
        raise RecordingError(
            f"{path} is not an MCAP file (starts with {head[:8]!r}, expected {MAGIC!r})",
            path=str(path),
        )
    stream.seek(0)
    return stream


def _batches(path: Path, stream: BinaryIO, source: LogSource) -> Iterator[RawBatch]:
    schemas: dict[int, Schema] = {}
    loose: list[Message] = []
    reader = _StreamReader(stream, emit_chunks=True, validate_crcs=True)
    n_read = 0
    footer_seen = truncated = False
    pending: Chunk | None = None  # a chunk waits for the MessageIndex records that follow it
    indexes: list[_RawIndex] = []
    try:
        with stream:
            for record in reader.records:
                if isinstance(record, _RawIndex):
                    if pending is not None:
                        indexes.append(record)
                    continue
                if pending is not None:
                    batch = _chunk_batch(pending, indexes, schemas, source)
                    pending, indexes = None, []
                    n_read += len(batch.channel)
                    yield batch
                if isinstance(record, Chunk):
                    if loose:
                        n_read += len(loose)
                        yield _loose_batch(loose)
                        loose = []
                    pending = record
                elif isinstance(record, Message):
                    loose.append(record)
                    if len(loose) >= _LOOSE_BATCH:
                        n_read += len(loose)
                        yield _loose_batch(loose)
                        loose = []
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    _add_channel(record, schemas, source)
                elif isinstance(record, Attachment):
                    source.attachments[record.name] = bytes(record.data)
                elif isinstance(record, Metadata):
                    source.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Footer):
                    footer_seen = True
    except EndOfFile:
        truncated = True
    except InvalidMagic as err:
        if not footer_seen:
            raise RecordingError(
                f"{path} is damaged after {n_read} messages (bad magic: {err}); "
                "try `mcap recover` to salvage it",
                path=str(path),
            ) from err
        source.warnings.append(f"{path}: the closing magic bytes are damaged; all records read")
    except _DAMAGE as err:
        raise RecordingError(
            f"{path} is damaged after {n_read} messages ({type(err).__name__}: {err}); "
            "try `mcap recover` to salvage it",
            path=str(path),
        ) from err
    if pending is not None:  # a complete chunk whose indexes were cut off
        try:
            batch = _chunk_batch(pending, [], schemas, source)
        except _DAMAGE as err:
            raise RecordingError(
                f"{path} is damaged after {n_read} messages ({type(err).__name__}: {err}); "
                "try `mcap recover` to salvage it",
                path=str(path),
            ) from err
        n_read += len(batch.channel)
        yield batch
    if loose:
        n_read += len(loose)
        yield _loose_batch(loose)
    if truncated:
        source.warnings.append(
            f"{path} is truncated (cut short after {n_read} intact messages); they are used, "
            "the rest (and the records written at the end: metadata, attachments) is lost"
        )


def _loose_batch(messages: list[Message]) -> RawBatch:
    data = [m.data for m in messages]
    lengths = np.fromiter((len(d) for d in data), dtype=np.int64, count=len(data))
    starts = np.zeros(len(data), dtype=np.int64)
    np.cumsum(lengths[:-1], out=starts[1:])
    return RawBatch(
        buffer=np.frombuffer(b"".join(data), dtype=np.uint8),
        channel=np.fromiter((m.channel_id for m in messages), dtype=np.int64),
        log_time=np.fromiter((m.log_time for m in messages), dtype=np.int64),
        start=starts,
        length=lengths,
        sequence=np.fromiter((m.sequence for m in messages), dtype=np.int64),
        publish_time=np.fromiter((m.publish_time for m in messages), dtype=np.int64),
    )


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "":
        data = bytes(chunk.data)
    elif chunk.compression == "zstd":
        import zstandard

        data = zstandard.ZstdDecompressor().decompress(
            chunk.data, max_output_size=chunk.uncompressed_size
        )
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    else:
        raise McapError(f"unsupported chunk compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise McapError(
            f"chunk decompressed to {len(data)} bytes, its header says {chunk.uncompressed_size}"
        )
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise McapError("chunk CRC mismatch (bit flip?)")
    return data


def _chunk_batch(
    chunk: Chunk, indexes: list[_RawIndex], schemas: dict[int, Schema], source: LogSource
) -> RawBatch:
    try:
        data = _decompress(chunk)
    except McapError:
        raise
    except Exception as err:  # zstandard.ZstdError, lz4's RuntimeError: corrupt compressed data
        raise McapError(f"chunk cannot be decompressed ({type(err).__name__}: {err})") from err
    if indexes:
        batch = _indexed_batch(data, indexes)
        if batch is not None:
            return batch
    return _scanned_batch(data, schemas, source)


_HEAD = 31  # opcode u8, length u64, channel_id u16, sequence u32, log_time u64, publish_time u64


def _indexed_batch(data: bytes, indexes: list[_RawIndex]) -> RawBatch | None:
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
    length = np.ascontiguousarray(head[:, 1:9]).view("<u8")[:, 0].astype(np.int64)
    ends = offsets + 9 + length
    if (
        np.any(head[:, 0] != _OP_MESSAGE)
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


def _scanned_batch(data: bytes, schemas: dict[int, Schema], source: LogSource) -> RawBatch:
    """The chunk's records walked one by one (chunks with Schema/Channel records, no index)."""
    fields: list[tuple[int, int, int, int]] = []
    starts: list[int] = []
    lengths: list[int] = []
    unpack_record = _RECORD_HEAD.unpack_from
    unpack_message = _MESSAGE_HEAD.unpack_from
    pos, end = 0, len(data)
    while pos < end:
        if pos + 9 > end:
            raise McapError(f"chunk record header cut at byte {pos} of {end}")
        opcode, length = unpack_record(data, pos)
        body = pos + 9
        pos = body + length
        if pos > end:
            raise McapError(f"chunk record of {length} bytes overruns the chunk ({end} bytes)")
        if opcode == _OP_MESSAGE:
            fields.append(unpack_message(data, body))
            starts.append(body + 22)
            lengths.append(length - 22)
        elif opcode == _OP_SCHEMA:
            schema = Schema.read(ReadDataStream(BytesIO(data[body:pos])))
            schemas[schema.id] = schema
        elif opcode == _OP_CHANNEL:
            _add_channel(Channel.read(ReadDataStream(BytesIO(data[body:pos]))), schemas, source)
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


def _add_channel(channel: Channel, schemas: dict[int, Schema], source: LogSource) -> None:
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
