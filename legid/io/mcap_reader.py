"""MCAP files: one sequential pass, chunk payloads scanned into :class:`RawBatch` es.

Records are walked in file order with every length bounded (:mod:`legid.io.mcap_records`);
chunks are decompressed and scanned by :mod:`legid.io.mcap_chunks`, which avoids one Python
object per message. Damage is skipped where it can be located, and said:

- a chunk whose record is intact but whose content is not (CRC, compression, inner records) is
  skipped, and the time span of its messages reported as lost;
- where the record structure itself breaks (zeroed or overwritten bytes), the walk resumes at
  the next chunk the summary's chunk index lists (when the footer and summary are intact);
  without a summary, what follows is lost (a cut file: "truncated");
- every chunk the index lists but the walk could not read is reported lost, with its times;
- after damage, records without a CRC of their own (messages outside chunks) are dropped,
  attachments are used only when their CRC matches, and metadata and attachments the walk
  missed are read through the summary's indexes.

Lost spans become gaps in the stamps, which the signal stage reports (``legid.signals``).
"""

from __future__ import annotations

import os
import stat
import struct
from collections.abc import Generator, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from mcap.records import Schema

from legid.errors import RecordingError
from legid.io.mcap_chunks import LooseMessages, MessageIndex, add_channel, chunk_batch
from legid.io.mcap_records import (
    MAGIC,
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_METADATA,
    OP_SCHEMA,
    ChunkHead,
    Damage,
    McapFile,
    Record,
    Summary,
    Truncated,
    parse_attachment,
    parse_channel,
    parse_chunk,
    parse_metadata,
    parse_schema,
    read_summary,
)
from legid.io.raw import LogSource, RawBatch

__all__ = ["MAGIC", "RawMessage", "iter_raw_messages", "open_checked", "open_mcap"]

_LOOSE_BATCH = 4096  # messages outside chunks are batched this many at a time
_NS = 1e-9

RawMessage = tuple[int, int, int, int, bytes]
"""(channel_id, sequence, log_time [ns], publish_time [ns], data)."""


def open_mcap(path: Path) -> LogSource:
    """Open an MCAP file; its batches are read lazily, in file order.

    Raises:
        RecordingError: the file is missing, not a regular file, empty, or not an MCAP file
            (damage found while reading is a warning in ``LogSource.warnings``, or a
            RecordingError when it cannot be located).
    """
    file = open_checked(path)
    source = LogSource(channels={}, batches=iter(()))
    source.batches = _Walk(path, file, source).batches()
    return source


def iter_raw_messages(path: str | os.PathLike[str]) -> Iterator[RawMessage]:
    """Every message record of an MCAP file, in file order, undecoded (for conformance checks).

    Raises:
        RecordingError: the file is missing, not an MCAP, or damaged beyond reading.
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


def open_checked(path: Path) -> McapFile:
    """The MCAP file at ``path``, open, its magic bytes checked.

    Raises:
        RecordingError: missing, not a regular file (a FIFO would block), empty, not MCAP.
    """
    try:
        info = path.stat()
    except OSError as err:
        raise RecordingError(
            f"cannot open {path}: {err.strerror}; check the path", path=str(path)
        ) from err
    if not stat.S_ISREG(info.st_mode):
        raise RecordingError(
            f"{path} is not a regular file (a FIFO, socket or device); expected an MCAP log",
            path=str(path),
        )
    try:
        stream: BinaryIO = path.open("rb")
    except OSError as err:
        raise RecordingError(
            f"cannot open {path}: {err.strerror}; check the path", path=str(path)
        ) from err
    size = os.fstat(stream.fileno()).st_size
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
    return McapFile(stream, size)


@dataclass
class _Lost:
    """A chunk that could not be read: where, its message times if known, and why."""

    offset: int
    start_ns: int | None
    end_ns: int | None
    reason: str


@dataclass
class _Walk:
    """One pass over an MCAP file (see the module docstring)."""

    path: Path
    file: McapFile
    source: LogSource
    schemas: dict[int, Schema] = field(default_factory=dict)
    n_read: int = 0
    first_ns: int | None = None
    read_chunks: set[int] = field(default_factory=set)
    seen: set[int] = field(default_factory=set)  # offsets of metadata/attachments read
    lost: list[_Lost] = field(default_factory=list)
    stop: Damage | None = None  # where the walk ended without a way to resume
    breaks: list[Damage] = field(default_factory=list)  # where the record structure broke
    damaged: bool = False  # a skip happened: unchecked records are no longer trusted
    data_end: bool = False
    dropped_loose: int = 0
    notes: list[str] = field(default_factory=list)
    _summary: Summary | None = None
    _summary_read: bool = False

    def batches(self) -> Iterator[RawBatch]:
        with self.file.stream:
            offset: int | None = len(MAGIC)
            while offset is not None:
                offset = yield from self._run(offset)
            yield from self._finish()

    def summary(self) -> Summary | None:
        if not self._summary_read:
            self._summary_read = True
            try:
                self._summary = read_summary(self.file)
            except Damage:
                self._summary = None
        return self._summary

    # ---------------------------------------------------------------- the walk
    def _run(self, offset: int) -> Generator[RawBatch, None, int | None]:
        """Walk from ``offset``; returns where to resume after damage, or None when done."""
        loose = LooseMessages()
        pending: tuple[Record, ChunkHead] | None = None
        indexes: list[MessageIndex] = []
        try:
            for record in self.file.records(offset):
                op = record.opcode
                if op == OP_MESSAGE_INDEX:
                    if pending is not None:
                        indexes.append(MessageIndex(record.body))
                    continue
                if pending is not None:
                    yield from self._chunk(*pending, indexes)
                    pending, indexes = None, []
                if op == OP_CHUNK:
                    if len(loose):
                        yield self._counted(loose.batch())
                    pending = self._chunk_head(record)
                elif op == OP_MESSAGE:
                    if self.damaged:
                        self.dropped_loose += 1
                        continue
                    loose.add(record)
                    if len(loose) >= _LOOSE_BATCH:
                        yield self._counted(loose.batch())
                else:
                    self._other(record)
        except Damage as stop:
            if pending is not None:  # a complete chunk whose indexes were cut off
                yield from self._chunk(*pending, [])
            if len(loose):
                yield self._counted(loose.batch())
            return self._resume(stop)
        if pending is not None:
            yield from self._chunk(*pending, indexes)
        if len(loose):
            yield self._counted(loose.batch())
        return None

    def _counted(self, batch: RawBatch) -> RawBatch:
        self.n_read += len(batch.channel)
        if len(batch.log_time):
            first = int(batch.log_time.min())
            self.first_ns = first if self.first_ns is None else min(self.first_ns, first)
        return batch

    def _chunk_head(self, record: Record) -> tuple[Record, ChunkHead] | None:
        try:
            return record, parse_chunk(record)
        except Damage as err:
            self._skip(_Lost(record.offset, None, None, err.reason))
            return None

    def _chunk(
        self, record: Record, head: ChunkHead, indexes: list[MessageIndex]
    ) -> Iterator[RawBatch]:
        try:
            batch = chunk_batch(head, record.offset, indexes, self.schemas, self.source)
        except Damage as err:
            self._skip(_Lost(record.offset, head.start_ns, head.end_ns, err.reason))
            return
        self.read_chunks.add(record.offset)
        if len(batch.channel):
            yield self._counted(batch)

    def _skip(self, lost: _Lost) -> None:
        self.lost.append(lost)
        self._damage()

    def _damage(self) -> None:
        """Note damage; the summary's channels are adopted at once, since the lost part may
        have held the Channel records that later messages need."""
        if self.damaged:
            return
        self.damaged = True
        summary = self.summary()
        if summary is not None:
            schemas = {**summary.schemas, **self.schemas}
            for channel in summary.channels.values():
                add_channel(channel, schemas, self.source)

    def _other(self, record: Record) -> None:
        """Schema, Channel, Metadata, Attachment, DataEnd; damage in one is skipped."""
        op = record.opcode
        try:
            if op == OP_SCHEMA:
                schema = parse_schema(record)
                self.schemas[schema.id] = schema
            elif op == OP_CHANNEL:
                add_channel(parse_channel(record), self.schemas, self.source)
            elif op in (OP_METADATA, OP_ATTACHMENT):
                self._named(record)
            elif op == OP_DATA_END:
                self._data_end(record)
        except Damage as err:
            self._damage()
            if op == OP_ATTACHMENT:
                self.source.damaged_attachments.add(err.name)
            self.notes.append(f"a record at byte {err.offset} is damaged ({err.reason}); "
                              "it is not used")

    def _named(self, record: Record) -> None:
        self.seen.add(record.offset)
        if record.opcode == OP_METADATA:
            name, values = parse_metadata(record)
            self.source.metadata[name] = values
        else:
            name, data = parse_attachment(record)
            self.source.attachments[name] = data

    def _data_end(self, record: Record) -> None:
        self.data_end = True
        if self.damaged or len(record.body) < 4:
            return  # after a skip the section's CRC cannot match
        (crc,) = struct.unpack_from("<I", record.body, 0)
        if crc and crc != self.file.crc_before:
            raise RecordingError(
                f"{self.path} is damaged: its data section CRC does not match (a bit flip in a "
                "record without a CRC of its own, which cannot be located); try `mcap recover`",
                path=str(self.path),
            )

    def _resume(self, stop: Damage) -> int | None:
        """Where to go on after the record structure broke at ``stop.offset`` (None: stop)."""
        if isinstance(stop, Truncated) and self.summary() is None:
            self.stop = stop
            return None
        if not isinstance(stop, Truncated) and stop.reason.startswith("the closing magic"):
            self.notes.append("the closing magic bytes are damaged; all records read")
            return None
        self._damage()
        self.breaks.append(stop)
        summary = self.summary()
        if summary is None:
            self.stop = stop
            return None
        later = [c.chunk_start_offset for c in summary.chunk_indexes
                 if c.chunk_start_offset > stop.offset]
        if not later:
            self.notes.append(
                f"damaged at byte {stop.offset} ({stop.reason}), after the last chunk; the "
                "rest was read through the summary"
            )
            return None
        return min(later)

    # ---------------------------------------------------------------- the end
    def _finish(self) -> Iterator[RawBatch]:
        summary = self.summary() if (self.damaged or self.stop is not None) else None
        if summary is not None:
            self._from_summary(summary)
            yield from self._missed_chunks(summary)
        warnings = self.source.warnings
        path = self.path
        lost = self._lost_chunks(summary)
        if lost:
            warnings.append(self._lost_warning(lost, summary))
        if self.dropped_loose:
            warnings.append(
                f"{path}: {self.dropped_loose} messages outside chunks after the damaged part "
                "cannot be verified (no CRC of their own) and were dropped"
            )
        warnings.extend(f"{path}: {note}" for note in self.notes)
        if self.stop is not None:
            warnings.append(self._stop_warning(self.stop))

    def _missed_chunks(self, summary: Summary) -> Iterator[RawBatch]:
        """Chunks the index lists that the walk passed over (a record length that swallowed
        them), read at their indexed offsets; what fails again stays lost."""
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            offset = index.chunk_start_offset
            if offset in self.read_chunks or any(item.offset == offset for item in self.lost):
                continue
            try:
                record = self.file.record_at(offset)
                if record.opcode != OP_CHUNK:
                    continue
                head = parse_chunk(record)
            except Damage:
                continue
            yield from self._chunk(record, head, [])

    def _from_summary(self, summary: Summary) -> None:
        """Channels, metadata and attachments the walk missed, from the summary."""
        schemas = {**summary.schemas, **self.schemas}
        for channel in summary.channels.values():
            add_channel(channel, schemas, self.source)
        indexed = [(m.offset, m.name) for m in summary.metadata_indexes] + [
            (a.offset, a.name) for a in summary.attachment_indexes
        ]
        for offset, name in indexed:
            if offset in self.seen:
                continue
            try:
                record = self.file.record_at(offset)
                if record.opcode not in (OP_METADATA, OP_ATTACHMENT):
                    raise Damage(offset, f"no metadata or attachment (opcode {record.opcode})")
                self._named(record)
            except Damage as err:
                self.notes.append(f"{name!r} (byte {offset}) cannot be read ({err.reason})")

    def _lost_chunks(self, summary: Summary | None) -> list[_Lost]:
        if summary is None:
            return self.lost
        return [
            _Lost(c.chunk_start_offset, c.message_start_time, c.message_end_time,
                  self._reason(c.chunk_start_offset))
            for c in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
            if c.chunk_start_offset not in self.read_chunks
        ]

    def _reason(self, offset: int) -> str:
        """Why the chunk at ``offset`` was not read: its own damage, else the last break of
        the record structure before it."""
        for lost in self.lost:
            if lost.offset == offset:
                return lost.reason
        before = [b for b in self.breaks if b.offset <= offset]
        return before[-1].reason if before else "not readable"

    def _lost_warning(self, lost: list[_Lost], summary: Summary | None) -> str:
        times = [t for item in lost for t in (item.start_ns, item.end_ns) if t is not None]
        origin = min([t for t in (self.first_ns, *times) if t is not None], default=0)
        spans = []
        for item in lost[:3]:
            if item.start_ns is None or item.end_ns is None:
                spans.append(f"byte {item.offset} (times unknown)")
            else:
                spans.append(f"{(item.start_ns - origin) * _NS:.3f}–"
                             f"{(item.end_ns - origin) * _NS:.3f} s")
        more = f" and {len(lost) - 3} more" if len(lost) > 3 else ""
        count = ""
        if summary is not None and summary.statistics is not None:
            missing = summary.statistics.message_count - self.n_read
            count = f" ({missing} of {summary.statistics.message_count} messages)"
        return (
            f"{self.path}: {len(lost)} damaged chunk(s) skipped ({lost[0].reason}); the messages"
            f"{count} logged at {', '.join(spans)}{more} (from the first message) are lost, a "
            "gap in every stream"
        )

    def _stop_warning(self, stop: Damage) -> str:
        path, size = self.path, self.file.size
        if self.data_end or self.file.opcode_at(stop.offset) in (OP_DATA_END, OP_FOOTER):
            return (
                f"{path} is cut short or damaged in its summary (byte {stop.offset} of {size}: "
                f"{stop.reason}); every message ({self.n_read}) was read"
            )
        if isinstance(stop, Truncated):
            ending = "" if self.seen else " (with the metadata and attachments written at the end)"
            return (
                f"{path} is truncated (cut short at byte {stop.offset} of {size} after "
                f"{self.n_read} intact messages); they are used, whatever followed is lost"
                f"{ending}"
            )
        return (
            f"{path} is damaged at byte {stop.offset} ({stop.reason}) and has no intact summary "
            f"to skip the damage: the {self.n_read} messages before it are used, the remaining "
            f"{size - stop.offset} bytes are lost; try `mcap recover` to salvage them"
        )
