"""ROS 1 bags and rosbag2 sqlite3 folders through rosbags; rosbag2 MCAP folders through our reader.

rosbags reads 0 messages from some real rosbag2 MCAP files that ``mcap`` reads fine (field
notes), so a rosbag2 folder whose storage is MCAP is read file by file with
:mod:`legid.io.mcap_reader`; rosbags handles only what needs it (``.bag``, ``.db3``).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.typesys import Stores, get_typestore

from legid.errors import RecordingError
from legid.io.mcap_reader import open_mcap
from legid.io.raw import ChannelInfo, LogSource, RawBatch, batch_from_payloads

__all__ = ["open_rosbag2_mcap", "open_with_rosbags"]

_BATCH = 4096
_FILE_SHIFT = 20  # channel id of file k's channel c: (k << 20) | c


def open_rosbag2_mcap(folder: Path, files: list[Path]) -> LogSource:
    """A rosbag2 folder of MCAP files (split bags), read in order as one log."""
    sources = [open_mcap(f) for f in files]
    merged = LogSource(channels={}, batches=iter(()))

    def batches() -> Iterator[RawBatch]:
        for k, source in enumerate(sources):
            for batch in source.batches:
                for cid, info in source.channels.items():
                    merged.channels.setdefault((k << _FILE_SHIFT) | cid, info)
                yield RawBatch(
                    buffer=batch.buffer,
                    channel=batch.channel | (k << _FILE_SHIFT),
                    log_time=batch.log_time,
                    start=batch.start,
                    length=batch.length,
                    sequence=batch.sequence,
                    publish_time=batch.publish_time,
                )
            for cid, info in source.channels.items():
                merged.channels.setdefault((k << _FILE_SHIFT) | cid, info)
            merged.attachments.update(source.attachments)
            merged.metadata.update(source.metadata)
            merged.warnings.extend(source.warnings)
            merged.damaged_attachments.update(source.damaged_attachments)

    merged.batches = batches()
    return merged


_MARK = re.compile(r'in "[^"]*", line (\d+), column (\d+)')


def one_line(message: str) -> str:
    """A library's multi-line message (a YAML error quotes the source and points at it with a
    caret) as one line: its first line, what was expected, and where."""
    lines = [line for line in message.splitlines() if line.strip()]
    if len(lines) <= 1:
        return message.strip()
    marks = [m for line in lines if (m := _MARK.search(line))]
    said = [line.strip() for line in lines[1:]
            if not line[:1].isspace() and not _MARK.search(line)]
    where = f" (line {marks[-1].group(1)}, column {marks[-1].group(2)})" if marks else ""
    return "; ".join([lines[0].strip().rstrip(":"), *said]) + where


def open_with_rosbags(path: Path) -> LogSource:
    """A ROS 1 ``.bag`` or a rosbag2 folder (sqlite3 storage) via rosbags' ``AnyReader``."""
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except (AnyReaderError, OSError, ValueError, KeyError) as err:
        raise RecordingError(
            f"cannot read {path} as a ROS bag: {one_line(str(err))}; expected a ROS 1 .bag or a "
            "rosbag2 folder",
            path=str(path),
        ) from err
    channels: dict[int, ChannelInfo] = {}
    ids: dict[int, int] = {}  # id(connection) -> channel id (connections are unhashable)
    for i, conn in enumerate(reader.connections):
        ids[id(conn)] = i
        encoding = "ros1" if reader.is2 is False else "cdr"
        channels[i] = ChannelInfo(
            topic=conn.topic,
            msgtype=conn.msgtype,
            encoding=encoding,
            deserialize=_deserializer(reader, conn.msgtype),
        )
    source = LogSource(channels=channels, batches=iter(()))

    def batches() -> Iterator[RawBatch]:
        cids: list[int] = []
        times: list[int] = []
        payloads: list[bytes] = []
        try:
            for conn, t, raw in reader.messages():
                cids.append(ids[id(conn)])
                times.append(t)
                payloads.append(bytes(raw))
                if len(payloads) >= _BATCH:
                    yield batch_from_payloads(cids, times, payloads)
                    cids, times, payloads = [], [], []
        except Exception as err:  # rosbags raises many kinds on damaged bags
            raise RecordingError(
                f"{path} is damaged ({type(err).__name__}: {err}); re-export or reindex the bag",
                path=str(path),
            ) from err
        finally:
            reader.close()
        if payloads:
            yield batch_from_payloads(cids, times, payloads)

    source.batches = batches()
    return source


def _deserializer(reader: AnyReader, msgtype: str) -> Any:
    # The typestore is captured now: AnyReader.close() replaces it with an empty one.
    typestore = reader.typestore
    if reader.is2:

        def deserialize(raw: bytes) -> Any:
            return typestore.deserialize_cdr(raw, msgtype)

    else:

        def deserialize(raw: bytes) -> Any:
            return typestore.deserialize_ros1(raw, msgtype)

    return deserialize
