"""Indexed MCAP files read by time range: only the chunks that overlap the range are read.

An MCAP file written to the end carries a summary: its schemas, channels, the time span of every
chunk (``ChunkIndex``) and the offsets of its attachments and metadata. From it, a time range
``[start_ns, stop_ns]`` of log times is read by seeking to the overlapping chunks, so that a long
log is analyzed block by block in bounded memory (``legid.streaming``). Files without a summary
(cut short, or written unindexed) are not indexed: :func:`log_index` returns None and the whole
file is read in one pass instead (``legid.io.mcap_reader``).
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Chunk, ChunkIndex, Schema

from legid.errors import RecordingError
from legid.io.mcap_reader import _DAMAGE, _add_channel, _chunk_batch, _open_checked, _RawIndex
from legid.io.raw import LogSource, RawBatch

__all__ = ["LogIndex", "log_index", "open_mcap_range"]

_OP_CHUNK, _OP_MESSAGE_INDEX = 0x06, 0x07
_RECORD_HEAD = struct.Struct("<BQ")


@dataclass(frozen=True)
class LogIndex:
    """What an indexed MCAP file's summary says without reading its messages.

    Attributes:
        start_ns: log time of the first message [ns].
        stop_ns: log time of the last message [ns].
        message_counts: topic -> number of messages (from the statistics record; empty without).
    """

    start_ns: int
    stop_ns: int
    message_counts: dict[str, int]

    @property
    def duration_s(self) -> float:
        """Span of the log times [s]."""
        return (self.stop_ns - self.start_ns) * 1e-9


def _summary_reader(stream: BinaryIO) -> SeekingReader | None:
    try:
        reader = SeekingReader(stream, validate_crcs=True)
        summary = reader.get_summary()
    except (*_DAMAGE, OSError, EOFError):
        return None
    if summary is None or not summary.chunk_indexes:
        return None
    return reader


def log_index(path: str | os.PathLike[str]) -> LogIndex | None:
    """The summary of the MCAP file at ``path``, or None when it has no chunk index (then it can
    only be read whole) or is not an MCAP file."""
    p = Path(path)
    if not p.is_file():
        return None
    try:
        stream = _open_checked(p)
    except RecordingError:
        return None
    with stream:
        reader = _summary_reader(stream)
        if reader is None:
            return None
        summary = reader.get_summary()
        assert summary is not None
        counts: dict[str, int] = {}
        if summary.statistics is not None:
            for cid, n in summary.statistics.channel_message_counts.items():
                channel = summary.channels.get(cid)
                if channel is not None:
                    counts[channel.topic] = counts.get(channel.topic, 0) + n
        chunks = summary.chunk_indexes
        return LogIndex(
            start_ns=min(c.message_start_time for c in chunks),
            stop_ns=max(c.message_end_time for c in chunks),
            message_counts=counts,
        )


def open_mcap_range(path: Path, start_ns: int, stop_ns: int) -> LogSource:
    """The messages of an indexed MCAP file whose log time lies in ``[start_ns, stop_ns]``, with
    every channel, attachment and metadata record of the file.

    Raises:
        RecordingError: the file is missing, not an MCAP, damaged, or has no chunk index.
    """
    stream = _open_checked(path)
    with stream:
        reader = _summary_reader(stream)
        if reader is None:
            raise RecordingError(
                f"{path} has no chunk index (written unindexed or cut short), so it cannot be "
                "read by time range; analyze it whole (--stream off) or re-index it with "
                "`mcap recover`",
                path=str(path),
            )
        summary = reader.get_summary()
        assert summary is not None
        source = LogSource(channels={}, batches=iter(()))
        schemas: dict[int, Schema] = dict(summary.schemas)
        for channel in summary.channels.values():
            _add_channel(channel, schemas, source)
        try:
            for attachment in reader.iter_attachments():
                source.attachments[attachment.name] = bytes(attachment.data)
            for metadata in reader.iter_metadata():
                source.metadata[metadata.name] = dict(metadata.metadata)
            wanted = sorted(
                (c for c in summary.chunk_indexes
                 if c.message_end_time >= start_ns and c.message_start_time <= stop_ns),
                key=lambda c: (c.message_start_time, c.chunk_start_offset),
            )
            batches = [
                _in_range(_read_chunk(stream, index, schemas, source), start_ns, stop_ns)
                for index in wanted
            ]
        except _DAMAGE as err:
            raise RecordingError(
                f"{path} is damaged ({type(err).__name__}: {err}); try `mcap recover` to "
                "salvage it",
                path=str(path),
            ) from err
    source.batches = _ordered(batches)
    return source


def _ordered(batches: list[RawBatch]) -> Iterator[RawBatch]:
    yield from (b for b in batches if len(b.channel))


def _read_chunk(
    stream: BinaryIO, index: ChunkIndex, schemas: dict[int, Schema], source: LogSource
) -> RawBatch:
    """The chunk at ``index`` with its message indexes, as one batch."""
    stream.seek(index.chunk_start_offset)
    data = stream.read(index.chunk_length + index.message_index_length)
    if len(data) < index.chunk_length:
        raise McapError(f"chunk at byte {index.chunk_start_offset} is cut short")
    opcode, length = _RECORD_HEAD.unpack_from(data, 0)
    if opcode != _OP_CHUNK:
        raise McapError(f"no chunk record at byte {index.chunk_start_offset} (opcode {opcode})")
    chunk = Chunk.read(ReadDataStream(BytesIO(data[9 : 9 + length])))
    indexes: list[_RawIndex] = []
    pos = index.chunk_length
    while pos + 9 <= len(data):
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        if opcode == _OP_MESSAGE_INDEX:
            indexes.append(_RawIndex(data[pos + 9 : pos + 9 + length]))
        pos += 9 + length
    return _chunk_batch(chunk, indexes, schemas, source)


def _in_range(batch: RawBatch, start_ns: int, stop_ns: int) -> RawBatch:
    keep = (batch.log_time >= start_ns) & (batch.log_time <= stop_ns)
    if keep.all():
        return batch
    return RawBatch(
        buffer=batch.buffer,
        channel=batch.channel[keep],
        log_time=batch.log_time[keep],
        start=batch.start[keep],
        length=batch.length[keep],
        sequence=batch.sequence[keep],
        publish_time=batch.publish_time[keep],
    )
