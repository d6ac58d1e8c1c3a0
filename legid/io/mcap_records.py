"""MCAP records read with every length bounded: by the file, by the record, by a global cap.

A log is untrusted input. The ``mcap`` package reads a length field and then asks the file for
that many bytes (a 2^62 length is a ``MemoryError``), and decompresses a chunk before comparing
its size with the declared one (a 66 KB zstd chunk can expand to gigabytes). Here a record's
body is read only when it lies inside the file, parsed from that body alone (so no inner length
can reach past it), and a chunk is decompressed into at most its declared size, itself capped
by :data:`MAX_CHUNK_BYTES`. Problems are :class:`Damage` (or :class:`Truncated` at the end of the
file) carrying the byte offset, for the readers to skip or report.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from io import BytesIO
from typing import Any, BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.records import (
    AttachmentIndex,
    Channel,
    ChunkIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)

__all__ = [
    "MAGIC",
    "MAX_CHUNK_BYTES",
    "ChunkHead",
    "Damage",
    "McapFile",
    "Record",
    "Summary",
    "Truncated",
    "decompress",
    "parse_attachment",
    "parse_channel",
    "parse_chunk",
    "parse_metadata",
    "parse_schema",
    "read_summary",
]

MAGIC = b"\x89MCAP0\r\n"
MAX_CHUNK_BYTES = 2**30
"""Largest decompressed chunk legid accepts [bytes] (writers use 1–8 MB chunks; a chunk holds
more only around one larger message)."""

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX = 7, 8, 9, 10
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 11, 12, 13, 14, 15
_HEAD = struct.Struct("<BQ")
_FOOTER_BYTES = 9 + 20 + len(MAGIC)  # footer record (opcode, length, 8 + 8 + 4) and magic


class Damage(Exception):  # noqa: N818 - an outcome of reading, not a programming error
    """The record at byte ``offset`` is not a valid MCAP record (``reason`` says why; ``name``
    is the attachment's or metadata record's name when it could be read)."""

    def __init__(self, offset: int, reason: str, name: str = "") -> None:
        super().__init__(f"at byte {offset}: {reason}")
        self.offset = offset
        self.reason = reason
        self.name = name


class Truncated(Damage):
    """The file ends inside the record at byte ``offset``."""


@dataclass(frozen=True)
class Record:
    """One record: its byte offset in the file, opcode and body (without opcode and length)."""

    offset: int
    opcode: int
    body: bytes

    @property
    def end(self) -> int:
        """Byte offset just after the record."""
        return self.offset + 9 + len(self.body)


class McapFile:
    """Bounded reads of an open MCAP file of ``size`` bytes.

    ``crc`` accumulates the CRC-32 of every byte :meth:`records` has walked, from the start of
    the file, for the data section check (valid only when the walk started at byte 0).
    """

    def __init__(self, stream: BinaryIO, size: int) -> None:
        self.stream = stream
        self.size = size
        self.crc = zlib.crc32(MAGIC)
        self.crc_before = self.crc  # the CRC before the last record walked

    def read_at(self, offset: int, length: int) -> bytes:
        """``length`` bytes at ``offset``; :class:`Truncated` when they are not all in the file."""
        if offset < 0 or length < 0 or offset + length > self.size:
            raise Truncated(offset, f"{length} bytes requested, the file has {self.size}")
        self.stream.seek(offset)
        data = self.stream.read(length)
        if len(data) != length:  # pragma: no cover - the file shrank while being read
            raise Truncated(offset, f"{length} bytes requested, {len(data)} read")
        return data

    def record_at(self, offset: int) -> Record:
        """The record starting at byte ``offset``."""
        if offset + 9 > self.size:
            raise Truncated(offset, "the file ends inside a record header")
        head = self.read_at(offset, 9)
        opcode, length = _HEAD.unpack(head)
        if opcode == 0:
            raise Damage(offset, "opcode 0 is not a record (zeroed or misaligned bytes)")
        if length > self.size - offset - 9:
            raise Truncated(
                offset, f"a record of {length} bytes overruns the end of the file ({self.size})"
            )
        body = self.stream.read(length)
        self.crc_before = self.crc
        self.crc = zlib.crc32(body, zlib.crc32(head, self.crc))
        return Record(offset, opcode, body)

    def opcode_at(self, offset: int) -> int | None:
        """The opcode byte at ``offset``, or None past the end of the file."""
        if not 0 <= offset < self.size:
            return None
        return self.read_at(offset, 1)[0]

    def records(self, offset: int) -> Iterator[Record]:
        """Records from byte ``offset`` up to and including the Footer (then checks the closing
        magic, raising :class:`Truncated` or :class:`Damage` at its offset)."""
        while True:
            record = self.record_at(offset)
            yield record
            offset = record.end
            if record.opcode == OP_FOOTER:
                if offset + len(MAGIC) > self.size:
                    raise Truncated(offset, "the file ends inside its closing magic bytes")
                if self.read_at(offset, len(MAGIC)) != MAGIC:
                    raise Damage(offset, "the closing magic bytes are damaged")
                return


@dataclass(frozen=True)
class ChunkHead:
    """A Chunk record's fields; ``data`` is a view of the (compressed) records."""

    start_ns: int
    end_ns: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    data: memoryview


def parse_chunk(record: Record) -> ChunkHead:
    """The fields of a Chunk record (:class:`Damage` when they do not fit its body)."""
    body = record.body
    try:
        start, end, size, crc, name_length = struct.unpack_from("<QQQII", body, 0)
        pos = 32 + name_length
        compression = body[32:pos].decode("utf-8")
        (data_length,) = struct.unpack_from("<Q", body, pos)
    except (struct.error, UnicodeDecodeError) as err:
        raise Damage(record.offset, f"chunk header unreadable ({err})") from err
    pos += 8
    if data_length > len(body) - pos:
        raise Damage(record.offset, f"chunk data of {data_length} bytes overruns its record")
    return ChunkHead(start, end, size, crc, compression, memoryview(body)[pos : pos + data_length])


def decompress(head: ChunkHead, offset: int) -> bytes:
    """The chunk's records, decompressed into at most the declared size, CRC checked.

    Raises:
        Damage: a declared size above :data:`MAX_CHUNK_BYTES`, output of another size than
            declared, corrupt compressed data, a CRC mismatch, an unknown compression.
    """
    size = head.uncompressed_size
    if size > MAX_CHUNK_BYTES:
        raise Damage(
            offset, f"chunk declares {size} bytes, more than legid's limit of {MAX_CHUNK_BYTES}"
        )
    try:
        data = _decompressed(head, offset)
    except Damage:
        raise
    except Exception as err:  # zstandard.ZstdError, lz4's RuntimeError: corrupt data
        raise Damage(offset, f"chunk cannot be decompressed ({type(err).__name__}: {err})") from err
    if len(data) != size:
        raise Damage(
            offset, f"chunk decompresses to {len(data)}+ bytes, its header declares {size}"
        )
    if head.uncompressed_crc and zlib.crc32(data) != head.uncompressed_crc:
        raise Damage(offset, "chunk CRC mismatch (bit flip?)")
    return data


def _decompressed(head: ChunkHead, offset: int) -> bytes:
    size = head.uncompressed_size
    if head.compression == "":
        return bytes(head.data)
    if head.compression == "zstd":
        import zstandard

        stated = zstandard.frame_content_size(head.data)
        if stated >= 0 and stated != size:  # zstandard allocates what the frame states
            raise Damage(offset, f"zstd frame states {stated} bytes, the chunk declares {size}")
        return zstandard.ZstdDecompressor().decompress(head.data, max_output_size=size)
    if head.compression == "lz4":
        import lz4.frame

        out: bytes = lz4.frame.LZ4FrameDecompressor().decompress(head.data, max_length=size + 1)
        return out
    raise Damage(offset, f"unsupported chunk compression {head.compression!r}")


def parse_attachment(record: Record) -> tuple[str, bytes]:
    """(name, data) of an Attachment record, its CRC checked when it has one."""
    body = record.body
    try:
        (name_length,) = struct.unpack_from("<I", body, 16)
        pos = 20 + name_length
        name = body[20:pos].decode("utf-8")
        (media_length,) = struct.unpack_from("<I", body, pos)
        pos += 4 + media_length
        (data_length,) = struct.unpack_from("<Q", body, pos)
        pos += 8
        if data_length > len(body) - pos - 4:
            raise Damage(record.offset, f"attachment data of {data_length} bytes overruns it",
                         name)
        data = body[pos : pos + data_length]
        (crc,) = struct.unpack_from("<I", body, pos + data_length)
    except (struct.error, UnicodeDecodeError) as err:
        raise Damage(record.offset, f"attachment unreadable ({err})") from err
    if crc and zlib.crc32(memoryview(body)[: pos + data_length]) != crc:
        raise Damage(record.offset, f"attachment {name!r} CRC mismatch (bit flip?)", name)
    return name, data


def parse_metadata(record: Record) -> tuple[str, dict[str, str]]:
    """(name, string map) of a Metadata record (:class:`Damage` if it is not one)."""
    try:
        metadata = Metadata.read(ReadDataStream(BytesIO(record.body)))
    except Exception as err:  # EndOfFile, struct.error, UnicodeDecodeError...
        raise Damage(record.offset, f"metadata record unreadable ({err})") from err
    return str(metadata.name), {str(k): str(v) for k, v in metadata.metadata.items()}


def parse_schema(record: Record) -> Schema:
    """A Schema record parsed from its body alone (:class:`Damage` if it is not one)."""
    try:
        schema: Schema = Schema.read(ReadDataStream(BytesIO(record.body)))
    except Exception as err:  # EndOfFile, struct.error, UnicodeDecodeError...
        raise Damage(record.offset, f"schema record unreadable ({err})") from err
    return schema


def parse_channel(record: Record) -> Channel:
    """A Channel record parsed from its body alone (:class:`Damage` if it is not one)."""
    try:
        channel: Channel = Channel.read(ReadDataStream(BytesIO(record.body)))
    except Exception as err:  # EndOfFile, struct.error, UnicodeDecodeError...
        raise Damage(record.offset, f"channel record unreadable ({err})") from err
    return channel


@dataclass
class Summary:
    """The summary section of an MCAP file (what its footer points to), checked by its CRC."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)
    attachment_indexes: list[AttachmentIndex] = field(default_factory=list)
    metadata_indexes: list[MetadataIndex] = field(default_factory=list)
    statistics: Statistics | None = None


_SUMMARY_KINDS: dict[int, Any] = {
    OP_SCHEMA: Schema, OP_CHANNEL: Channel, OP_CHUNK_INDEX: ChunkIndex,
    OP_ATTACHMENT_INDEX: AttachmentIndex, OP_METADATA_INDEX: MetadataIndex,
    OP_STATISTICS: Statistics,
}


def read_summary(file: McapFile) -> Summary | None:
    """The file's summary, or None when its footer, summary or summary CRC is not intact (or
    it has no summary section)."""
    if file.size < len(MAGIC) + _FOOTER_BYTES:
        return None
    footer_at = file.size - _FOOTER_BYTES
    tail = file.read_at(footer_at, _FOOTER_BYTES)
    opcode, length = _HEAD.unpack_from(tail, 0)
    if opcode != OP_FOOTER or length != 20 or tail[-len(MAGIC) :] != MAGIC:
        return None
    summary_start, _, summary_crc = struct.unpack_from("<QQI", tail, 9)
    if summary_start == 0 or not len(MAGIC) <= summary_start <= footer_at:
        return None
    section = file.read_at(summary_start, footer_at - summary_start)
    if summary_crc and zlib.crc32(tail[:25], zlib.crc32(section)) != summary_crc:
        return None
    summary = Summary()
    pos = 0
    try:
        while pos < len(section):
            opcode, length = _HEAD.unpack_from(section, pos)
            body = section[pos + 9 : pos + 9 + length]
            if len(body) != length:
                return None
            pos += 9 + length
            kind = _SUMMARY_KINDS.get(opcode)
            if kind is None:
                continue
            item = kind.read(ReadDataStream(BytesIO(body)))
            if isinstance(item, Schema):
                summary.schemas[item.id] = item
            elif isinstance(item, Channel):
                summary.channels[item.id] = item
            elif isinstance(item, ChunkIndex):
                summary.chunk_indexes.append(item)
            elif isinstance(item, AttachmentIndex):
                summary.attachment_indexes.append(item)
            elif isinstance(item, MetadataIndex):
                summary.metadata_indexes.append(item)
            else:
                summary.statistics = item
    except Exception:  # struct.error, EndOfFile, UnicodeDecodeError...: not a usable summary
        return None
    return summary
