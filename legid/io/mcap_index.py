"""Indexed MCAP files read by time range: only the chunks that overlap the range are read.

An MCAP file written to the end carries a summary: its schemas, channels, the time span of every
chunk (``ChunkIndex``) and the offsets of its attachments and metadata. From it, a time range
``[start_ns, stop_ns]`` of log times is read by seeking to the overlapping chunks, so that a long
log is analyzed block by block in bounded memory (``legid.streaming``). Files without an intact
summary (cut short, written unindexed, or damaged at the end) are not indexed: :func:`log_index`
returns None and the whole file is read in one pass instead (``legid.io.mcap_reader``). Every
offset and length of the summary is checked against the file before it is read
(``legid.io.mcap_records``); a damaged chunk in the range is skipped with a warning, as the
sequential reader does.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.records import ChunkIndex, Schema

from legid.errors import RecordingError
from legid.io.mcap_chunks import MessageIndex, add_channel, chunk_batch
from legid.io.mcap_reader import open_checked
from legid.io.mcap_records import (
    OP_ATTACHMENT,
    OP_CHUNK,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    Damage,
    McapFile,
    Summary,
    parse_attachment,
    parse_chunk,
    parse_metadata,
    read_summary,
)
from legid.io.raw import LogSource, RawBatch

__all__ = ["LogIndex", "log_index", "open_mcap_range"]

_NS = 1e-9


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


def _indexed_summary(file: McapFile) -> Summary | None:
    try:
        summary = read_summary(file)
    except Damage:
        return None
    if summary is None or not summary.chunk_indexes:
        return None
    return summary


def log_index(path: str | os.PathLike[str]) -> LogIndex | None:
    """The summary of the MCAP file at ``path``, or None when it has no intact chunk index
    (then it can only be read whole) or is not an MCAP file."""
    p = Path(path)
    if not p.is_file():
        return None
    try:
        file = open_checked(p)
    except RecordingError:
        return None
    with file.stream:
        summary = _indexed_summary(file)
    if summary is None:
        return None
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
        RecordingError: the file is missing, not an MCAP, or has no intact chunk index.
    """
    file = open_checked(path)
    with file.stream:
        summary = _indexed_summary(file)
        if summary is None:
            raise RecordingError(
                f"{path} has no intact chunk index (written unindexed, cut short or damaged at "
                "the end), so it cannot be read by time range; analyze it whole (`stream='off'`) "
                "or re-index it with `mcap recover`",
                path=str(path),
            )
        source = LogSource(channels={}, batches=iter(()))
        schemas: dict[int, Schema] = dict(summary.schemas)
        for channel in summary.channels.values():
            add_channel(channel, schemas, source)
        _named_records(file, summary, source, path)
        wanted = sorted(
            (c for c in summary.chunk_indexes
             if c.message_end_time >= start_ns and c.message_start_time <= stop_ns),
            key=lambda c: (c.message_start_time, c.chunk_start_offset),
        )
        origin = min(c.message_start_time for c in summary.chunk_indexes)
        batches = []
        for index in wanted:
            try:
                batch = _read_chunk(file, index, schemas, source)
            except Damage as err:
                source.warnings.append(
                    f"{path}: the chunk at byte {index.chunk_start_offset} is damaged "
                    f"({err.reason}); skipped: the messages logged at "
                    f"{(index.message_start_time - origin) * _NS:.3f}–"
                    f"{(index.message_end_time - origin) * _NS:.3f} s (from the first message) "
                    "are lost, a gap in every stream"
                )
                continue
            batches.append(_in_range(batch, start_ns, stop_ns))
    source.batches = _ordered(batches)
    return source


def _named_records(file: McapFile, summary: Summary, source: LogSource, path: Path) -> None:
    """The metadata and attachments the summary indexes; a damaged one is left out, said."""
    indexed = [(m.offset, m.name) for m in summary.metadata_indexes] + [
        (a.offset, a.name) for a in summary.attachment_indexes
    ]
    for offset, name in sorted(indexed):
        try:
            record = file.record_at(offset)
            if record.opcode == OP_METADATA:
                key, values = parse_metadata(record)
                source.metadata[key] = values
            elif record.opcode == OP_ATTACHMENT:
                key, data = parse_attachment(record)
                source.attachments[key] = data
            else:
                raise Damage(offset, f"no metadata or attachment (opcode {record.opcode})")
        except Damage as err:
            if name in {a.name for a in summary.attachment_indexes}:
                source.damaged_attachments.add(name)
            source.warnings.append(f"{path}: {name!r} (byte {offset}) cannot be read "
                                   f"({err.reason}); it is not used")


def _ordered(batches: list[RawBatch]) -> Iterator[RawBatch]:
    yield from (b for b in batches if len(b.channel))


def _read_chunk(
    file: McapFile, index: ChunkIndex, schemas: dict[int, Schema], source: LogSource
) -> RawBatch:
    """The chunk at ``index`` with its message indexes, as one batch (:class:`Damage` if not
    intact)."""
    offset = index.chunk_start_offset
    record = file.record_at(offset)
    if record.opcode != OP_CHUNK:
        raise Damage(offset, f"no chunk record there (opcode {record.opcode})")
    head = parse_chunk(record)
    indexes: list[MessageIndex] = []
    pos, end = record.end, min(record.end + index.message_index_length, file.size)
    while pos < end:
        try:
            item = file.record_at(pos)
        except Damage:
            break  # the message indexes only speed reading up: scan the chunk instead
        if item.opcode == OP_MESSAGE_INDEX:
            indexes.append(MessageIndex(item.body))
        pos = item.end
    return chunk_batch(head, offset, indexes, schemas, source)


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
