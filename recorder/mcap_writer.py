"""Write a recording as a ROS 2 MCAP file that follows the log contract (``legid.schema``).

The only module that writes MCAP. Messages are serialized in bulk with the vectorized CDR
layouts of :mod:`legid.io.cdr` (checked byte for byte against rosbags in the tests), interleaved
in stamp order with ``log_time = publish_time = header.stamp``, and stored in zstd chunks.
:class:`McapStream` writes a recording block by block while it runs (memory bounded);
:func:`write_mcap` writes whole arrays. The file is written beside the target and committed
(``legid.outputs.AtomicFile``), so a failure never leaves a partial log.
"""

from __future__ import annotations

import contextlib
import io
import os
import struct
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer
from numpy.typing import NDArray
from rosbags.typesys import Stores, get_typestore

from legid import schema
from legid.errors import OutputError, RecordingError
from legid.io import cdr
from legid.outputs import AtomicFile
from legid.recording import ImuSamples, JointSamples, PoseSamples, WrenchSamples

__all__ = ["McapStream", "write_mcap"]

_LIBRARY = "legid-record"
_CHUNK_SIZE = 4 * 1024 * 1024  # [bytes] fewer, larger zstd chunks: faster to write and read


def _qos(durability: int) -> str:
    """rosbag2's YAML ``offered_qos_profiles``: keep-last, reliable, ``durability`` (1 = transient
    local, 2 = volatile), infinite deadline/lifespan/lease as rmw reports them."""
    infinite = "\n    sec: 2147483647\n    nsec: 4294967295"
    return (
        "- history: 1\n  depth: 1\n  reliability: 1\n"
        f"  durability: {durability}\n  deadline:{infinite}\n  lifespan:{infinite}\n"
        f"  liveliness: 1\n  liveliness_lease_duration:{infinite}\n"
        "  avoid_ros_namespace_conventions: false"
    )


_QOS_VOLATILE = _qos(2)
_QOS_TRANSIENT_LOCAL = _qos(1)


@dataclass(frozen=True)
class _Stream:
    """One channel's messages, already serialized: ``payloads`` (N, size) with stamps (N,)."""

    topic: str
    msgtype: str
    t_ns: NDArray[np.int64]
    payloads: NDArray[np.uint8]
    qos: str = _QOS_VOLATILE


def write_mcap(
    path: str | os.PathLike[str],
    *,
    joints: JointSamples,
    imu: ImuSamples | None,
    urdf: str,
    metadata: Mapping[str, str],
    truth: Mapping[str, str] | None = None,
    contacts: Mapping[str, WrenchSamples] | None = None,
    commanded: JointSamples | None = None,
    base_pose: PoseSamples | None = None,
    force: bool = False,
) -> None:
    """Write a log-contract MCAP file from whole arrays (one :class:`McapStream` block).

    Args:
        path: the ``.mcap`` file to create.
        joints: measured joint states -> ``/joint_states``.
        imu: IMU samples -> ``/imu/data`` (``header.frame_id`` = the IMU link), or None.
        urdf: robot description -> ``/robot_description`` (transient local) and attachment
            ``robot.urdf``.
        metadata: the ``legid`` metadata record (string values).
        truth: the ``legid.truth`` metadata record (JSON strings), when known.
        contacts: foot name -> contact wrench -> ``/contacts/<foot>``.
        commanded: commanded joint torques -> ``/commands/joint_torque``.
        base_pose: world_from_base poses -> ``/tf``.
        force: replace an existing file.

    Raises:
        RecordingError: the target exists (without ``force``), an array has the wrong shape,
            or the file cannot be written.
    """
    _check_records(path, metadata, truth)
    with McapStream(path, urdf=urdf, force=force) as stream:
        stream.add(joints=joints, imu=imu, contacts=contacts, commanded=commanded,
                   base_pose=base_pose)
        stream.finish(metadata, truth)


def _check_records(
    path: str | os.PathLike[str], metadata: Mapping[str, str], truth: Mapping[str, str] | None
) -> dict[str, dict[str, str]]:
    records = {schema.METADATA_NAME: dict(metadata)}
    if truth is not None:
        records[schema.TRUTH_METADATA_NAME] = dict(truth)
    for name, record in records.items():
        bad = [key for key, value in record.items() if not isinstance(value, str)]
        if bad:
            raise RecordingError(
                f"metadata record {name!r} needs string values; {bad[:3]} are not: "
                "encode them as JSON strings",
                path=str(path),
            )
    return records


class McapStream:
    """A log-contract MCAP file written block by block as a recording runs.

    Memory does not grow with the duration: messages go to zstd chunks of
    :data:`_CHUNK_SIZE` that are written out as they fill, and only the chunk index stays.
    Blocks must follow each other in time (every stamp of a block before every stamp of the
    next); within a block, messages are interleaved in stamp order (ties keep the topic order
    robot description, joints, IMU, contacts, commanded torques, tf), so the file is the same,
    byte for byte, whatever the block sizes. The file is built under a temporary name and
    committed by :meth:`finish` (linked without replacing, unless ``force``); an exception in
    the ``with`` block, or :meth:`discard`, leaves no file.

    Args:
        path: the ``.mcap`` file to create.
        urdf: the robot description (``/robot_description`` at the first stamp and the
            ``robot.urdf`` attachment).
        force: replace an existing file.

    Raises:
        RecordingError: the target exists (without ``force``) or cannot be written.
    """

    def __init__(self, path: str | os.PathLike[str], *, urdf: str, force: bool = False) -> None:
        self._target = Path(path)
        if self._target.exists() and not force:
            raise RecordingError(
                f"{self._target} already exists; choose another path or pass force=True "
                "(--force)", path=str(self._target))
        try:
            self._file = AtomicFile(self._target, force=force)
        except OutputError as err:
            raise RecordingError(str(err), path=str(self._target)) from err
        try:
            self._out = self._file.open("wb")
        except BaseException:
            self._file.discard()
            raise
        self._urdf = urdf
        try:  # an exception (or a signal) here must not leave the temporary file
            self._typestore = get_typestore(Stores.ROS2_HUMBLE)
            self._writer = Writer(self._out, chunk_size=_CHUNK_SIZE,  # type: ignore[arg-type]
                                  compression=CompressionType.ZSTD)
            self._writer.start(profile=schema.MCAP_PROFILE, library=_LIBRARY)
        except BaseException:
            self.discard()
            raise
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._first_stamp: int | None = None
        self._last_stamp = -1

    def add(
        self,
        *,
        joints: JointSamples,
        imu: ImuSamples | None = None,
        contacts: Mapping[str, WrenchSamples] | None = None,
        commanded: JointSamples | None = None,
        base_pose: PoseSamples | None = None,
    ) -> None:
        """Append one block of samples (the topics of the first block fix the file's topics).

        Raises:
            RecordingError: an array has the wrong shape, or the block starts before the end
                of the previous one.
        """
        first = self._first_stamp is None
        streams = _streams(joints=joints, imu=imu, urdf=self._urdf if first else None,
                           contacts=contacts or {}, commanded=commanded, base_pose=base_pose)
        stamps = np.concatenate([s.t_ns for s in streams])
        if not len(stamps):
            return
        if int(stamps.min()) < self._last_stamp:
            raise RecordingError(
                f"a block starts at {int(stamps.min())} ns, before the previous block's last "
                f"stamp {self._last_stamp} ns; add blocks in time order", path=str(self._target))
        if first:
            self._first_stamp = int(stamps.min())
            for s in streams:
                self._register(s)
        channel_ids = [self._channels[s.topic] for s in streams]
        which = np.concatenate([np.full(len(s.t_ns), k, dtype=np.int64)
                                for k, s in enumerate(streams)])
        rows = np.concatenate([np.arange(len(s.t_ns), dtype=np.int64) for s in streams])
        order = np.argsort(stamps, kind="stable")
        blobs = [s.payloads.tobytes() for s in streams]
        sizes = [s.payloads.shape[1] for s in streams]
        offsets = [self._sequence[s.topic] for s in streams]
        messages = zip(stamps[order].tolist(), which[order].tolist(), rows[order].tolist(),
                       strict=True)
        if not _add_messages_fast(self._writer, messages, channel_ids, blobs, sizes, offsets):
            add = self._writer.add_message
            for t, k, i in messages:
                size = sizes[k]
                add(channel_ids[k], log_time=t, data=blobs[k][i * size : (i + 1) * size],
                    publish_time=t, sequence=offsets[k] + i)
        for s in streams:
            self._sequence[s.topic] += len(s.t_ns)
        self._last_stamp = int(stamps.max())

    def _register(self, s: _Stream) -> None:
        if s.msgtype not in self._schemas:
            text, _ = self._typestore.generate_msgdef(s.msgtype, ros_version=2)
            self._schemas[s.msgtype] = self._writer.register_schema(
                name=s.msgtype, encoding=schema.SCHEMA_ENCODING, data=text.encode()
            )
        self._channels[s.topic] = self._writer.register_channel(
            topic=s.topic, message_encoding=schema.MESSAGE_ENCODING,
            schema_id=self._schemas[s.msgtype], metadata={"offered_qos_profiles": s.qos},
        )
        self._sequence[s.topic] = 0

    def finish(self, metadata: Mapping[str, str], truth: Mapping[str, str] | None = None) -> Path:
        """Write the URDF attachment, the metadata records and the summary; commit the file.

        Raises:
            RecordingError: a record value is not a string, or the file cannot be committed.
        """
        records = _check_records(self._target, metadata, truth)
        log_start = self._first_stamp or 0
        self._writer.add_attachment(
            log_time=log_start, create_time=log_start, name=schema.URDF_ATTACHMENT_NAME,
            media_type=schema.URDF_MEDIA_TYPE, data=self._urdf.encode(),
        )
        for name, record in records.items():
            self._writer.add_metadata(name, record)
        self._writer.finish()
        try:
            self._out.close()
            return self._file.commit()
        except (OSError, OutputError) as err:
            self.discard()
            raise RecordingError(f"cannot write {self._target}: {err}",
                                 path=str(self._target)) from err

    def discard(self) -> None:
        """Remove the temporary file; the target is not touched."""
        with contextlib.suppress(OSError):
            self._out.close()
        self._file.discard()

    def __enter__(self) -> McapStream:
        return self

    def __exit__(self, kind: type[BaseException] | None, *exc: object) -> None:
        if kind is not None:
            self.discard()
        else:
            self._file.discard()  # not finished: no file (no-op after a commit)


_MESSAGE_OPCODE = int(Opcode.MESSAGE)
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, 2 times


def _add_messages_fast(
    writer: Writer,
    messages: Iterator[tuple[int, int, int]],
    channel_ids: list[int],
    blobs: list[bytes],
    sizes: list[int],
    offsets: list[int],
) -> bool:
    """What ``Writer.add_message`` does for each (stamp, stream, row), 5× faster: the same
    statistics, message indexes, record bytes and chunk boundaries (``tests/test_mcap_stream.py``
    checks the bytes). Returns False, having added nothing, when this ``mcap`` version's writer
    does not have the internals relied on (the caller then uses ``add_message``)."""
    try:
        builder = writer._Writer__chunk_builder  # type: ignore[attr-defined]
        stats = writer._Writer__statistics  # type: ignore[attr-defined]
        limit = writer._Writer__chunk_size  # type: ignore[attr-defined]
        finalize = writer._Writer__maybe_finalize_chunk  # type: ignore[attr-defined]
        buffer = builder.record_writer._buffer
        counts = stats.channel_message_counts
        indices = builder.message_indices
    except AttributeError:
        return False
    if not isinstance(buffer, io.BytesIO) or not isinstance(limit, int):
        return False
    head = _MESSAGE_HEAD.pack
    for t, k, i in messages:
        size = sizes[k]
        channel = channel_ids[k]
        if stats.message_count == 0:
            stats.message_start_time = t
        else:
            stats.message_start_time = min(t, stats.message_start_time)
        stats.message_end_time = max(t, stats.message_end_time)
        counts[channel] += 1
        stats.message_count += 1
        if builder.num_messages == 0:
            builder.message_start_time = t
        else:
            builder.message_start_time = min(builder.message_start_time, t)
        builder.message_end_time = max(builder.message_end_time, t)
        index = indices.get(channel)
        if not index:
            index = indices[channel] = MessageIndex(channel_id=channel, records=[])
        index.records.append((t, buffer.tell()))
        builder.num_messages += 1
        buffer.write(head(_MESSAGE_OPCODE, 22 + size, channel, offsets[k] + i, t, t))
        buffer.write(blobs[k][i * size : (i + 1) * size])
        if buffer.tell() > limit:
            finalize()
            buffer = builder.record_writer._buffer
    return True


def _streams(
    *,
    joints: JointSamples,
    imu: ImuSamples | None,
    urdf: str | None,
    contacts: Mapping[str, WrenchSamples],
    commanded: JointSamples | None,
    base_pose: PoseSamples | None,
) -> list[_Stream]:
    t0 = int(joints.t_ns[0]) if len(joints.t_ns) else 0
    streams = [] if urdf is None else [_string_stream(schema.ROBOT_DESCRIPTION_TOPIC, urdf, t0)]
    streams.append(_joint_stream(schema.JOINT_STATES_TOPIC, joints))
    if imu is not None:
        streams.append(_imu_stream(imu))
    for foot, wrench in contacts.items():
        streams.append(_wrench_stream(schema.CONTACT_TOPIC_PREFIX + foot, wrench))
    if commanded is not None:
        streams.append(_joint_stream(schema.COMMANDED_TORQUE_TOPIC, commanded))
    if base_pose is not None:
        streams.append(_tf_stream(base_pose))
    return streams


def _stamps(what: str, t_ns: NDArray[np.int64]) -> NDArray[np.int64]:
    t = np.asarray(t_ns)
    if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
        raise RecordingError(f"{what}: expected (N,) integer stamps [ns], got {t.dtype} {t.shape}")
    if len(t) and int(t.min()) < 0:
        raise RecordingError(f"{what}: stamps must be >= 0 ns, found {int(t.min())}")
    return t.astype(np.int64)


def _columns(
    what: str, array: NDArray[np.float64] | None, n: int, width: int
) -> NDArray[np.float64] | None:
    if array is None:
        return None
    a = np.asarray(array, dtype=np.float64)
    if a.shape != (n, width):
        raise RecordingError(f"{what}: expected shape ({n}, {width}), got {a.shape}")
    return a


def _required(what: str, array: NDArray[np.float64], n: int, width: int) -> NDArray[np.float64]:
    a = _columns(what, array, n, width)
    assert a is not None
    return a


def _joint_stream(topic: str, joints: JointSamples) -> _Stream:
    t = _stamps(topic, joints.t_ns)
    n, width = len(t), len(joints.names)
    values = {
        cdr.POSITION: _columns(f"{topic} position", joints.position, n, width),
        cdr.VELOCITY: _columns(f"{topic} velocity", joints.velocity, n, width),
        cdr.EFFORT: _columns(f"{topic} effort", joints.effort, n, width),
    }
    present = {k: v for k, v in values.items() if v is not None}
    layout = cdr.joint_state_layout(
        "", joints.names, *(width if k in present else 0 for k in values)
    )
    return _Stream(topic, schema.JOINT_STATE_TYPE, t, layout.pack(t, present))


def _imu_stream(imu: ImuSamples) -> _Stream:
    topic = schema.IMU_TOPIC
    t = _stamps(topic, imu.t_ns)
    n = len(t)
    values: dict[str, NDArray[np.float64]] = {
        cdr.ANGULAR_VELOCITY: _required(f"{topic} angular_velocity", imu.angular_velocity, n, 3),
        cdr.LINEAR_ACCELERATION: _required(
            f"{topic} linear_acceleration", imu.linear_acceleration, n, 3
        ),
    }
    orientation = _columns(f"{topic} orientation_xyzw", imu.orientation_xyzw, n, 4)
    if orientation is None:
        # REP 145: orientation_covariance[0] = -1 says "no orientation estimate".
        no_estimate = np.zeros((n, 9))
        no_estimate[:, 0] = -1.0
        values[cdr.ORIENTATION_COV] = no_estimate
    else:
        values[cdr.ORIENTATION] = orientation
    layout = cdr.imu_layout(imu.frame_id)
    return _Stream(topic, schema.IMU_TYPE, t, layout.pack(t, values))


def _wrench_stream(topic: str, wrench: WrenchSamples) -> _Stream:
    t = _stamps(topic, wrench.t_ns)
    values = {
        cdr.FORCE: _required(f"{topic} force", wrench.force, len(t), 3),
        cdr.TORQUE: _required(f"{topic} torque", wrench.torque, len(t), 3),
    }
    layout = cdr.wrench_stamped_layout(wrench.frame_id)
    return _Stream(topic, schema.WRENCH_STAMPED_TYPE, t, layout.pack(t, values))


def _tf_stream(pose: PoseSamples) -> _Stream:
    topic = schema.TF_TOPIC
    t = _stamps(topic, pose.t_ns)
    values = {
        cdr.TRANSLATION: _required(f"{topic} translation", pose.translation, len(t), 3),
        cdr.ROTATION: _required(f"{topic} rotation_xyzw", pose.rotation_xyzw, len(t), 4),
    }
    layout = cdr.tf_message_layout(pose.parent_frame, pose.child_frame)
    return _Stream(topic, schema.TF_MESSAGE_TYPE, t, layout.pack(t, values))


def _string_stream(topic: str, text: str, t_ns: int) -> _Stream:
    layout = cdr.LayoutBuilder().string(text).build()
    payload = np.frombuffer(layout.template, dtype=np.uint8)[None, :].copy()
    return _Stream(
        topic,
        schema.STRING_TYPE,
        np.array([t_ns], dtype=np.int64),
        payload,
        qos=_QOS_TRANSIENT_LOCAL,
    )
