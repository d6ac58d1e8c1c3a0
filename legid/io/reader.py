"""``read_recording``: any supported log -> :class:`legid.recording.Recording`."""

from __future__ import annotations

import os
import stat
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from legid import schema
from legid.errors import RecordingError, SchemaError
from legid.io import cdr
from legid.io.assemble import (
    clean_stamps,
    drop_nonfinite,
    joint_group_samples,
    merge_joint_groups,
    report_gaps,
)
from legid.io.decode import KINDS, ChannelDecoder, Group
from legid.io.mcap_index import open_mcap_range
from legid.io.mcap_reader import MAGIC, open_mcap
from legid.io.metadata import checked_metadata, checked_truth
from legid.io.raw import ChannelInfo, LogSource
from legid.io.rosbag import open_rosbag2_mcap, open_with_rosbags
from legid.io.topics import TopicMap
from legid.recording import ImuSamples, JointSamples, PoseSamples, Recording, WrenchSamples

__all__ = ["list_topics", "open_log", "read_recording"]


def open_log(
    path: str | os.PathLike[str], *, time_range: tuple[int, int] | None = None
) -> LogSource:
    """Open an MCAP file, a rosbag2 folder (MCAP or sqlite3) or a ROS 1 bag.

    Args:
        path: the log.
        time_range: (start, stop) log times [ns]: only the messages in between (inclusive),
            read through the chunk index of an indexed MCAP file (``legid.io.mcap_index``).

    Raises:
        RecordingError: missing path, a format legid does not read, or a time range asked of a
            log that is not an indexed MCAP file.
    """
    p = Path(path)
    try:
        mode = p.stat().st_mode
    except OSError as err:
        reason = "does not exist" if not p.exists() else f"cannot be read ({err.strerror})"
        raise RecordingError(f"{p} {reason}; check the path", path=str(p)) from err
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        raise RecordingError(
            f"{p} is not a regular file or a folder (a FIFO, socket or device); expected an "
            "MCAP file, a rosbag2 folder or a ROS 1 bag",
            path=str(p),
        )
    if time_range is not None:
        if not p.is_file():
            raise RecordingError(
                f"{p} is a folder: reading by time range needs a single indexed MCAP file; "
                "analyze it whole (`stream='off'`)",
                path=str(p),
            )
        return open_mcap_range(p, *time_range)
    if p.is_dir():
        mcaps = sorted(p.glob("*.mcap"), key=_split_index)
        if mcaps:
            return open_rosbag2_mcap(p, mcaps)
        if any(p.glob("*.db3")):
            return open_with_rosbags(p)
        raise RecordingError(
            f"{p} is a folder without .mcap or .db3 files; expected a rosbag2 folder",
            path=str(p),
        )
    with p.open("rb") as f:
        head = f.read(13)
    if head.startswith(b"#ROSBAG V2.0"):
        return open_with_rosbags(p)
    if head[: len(MAGIC)] == MAGIC or not head:
        return open_mcap(p)
    raise RecordingError(
        f"{p} is neither an MCAP file nor a ROS bag (starts with {head[:8]!r})", path=str(p)
    )


def _split_index(f: Path) -> tuple[int, str]:
    stem = f.stem.rsplit("_", 1)
    return (int(stem[1]) if len(stem) == 2 and stem[1].isdigit() else 0, f.name)


def list_topics(path: str | os.PathLike[str]) -> dict[str, tuple[str, int]]:
    """Topic -> (message type, message count) of a log (reads the whole log once)."""
    source = open_log(path)
    counts: dict[int, int] = {}
    for batch in source.batches:
        ids, n = np.unique(batch.channel, return_counts=True)
        for cid, k in zip(ids.tolist(), n.tolist(), strict=True):
            counts[cid] = counts.get(cid, 0) + k
    out: dict[str, tuple[str, int]] = {}
    for cid, info in source.channels.items():
        previous = out.get(info.topic, (info.msgtype, 0))[1]
        out[info.topic] = (info.msgtype, previous + counts.get(cid, 0))
    return out


def _describe(topics: dict[str, tuple[str, int]]) -> str:
    if not topics:
        return "the log has no topics"
    return "topics present: " + ", ".join(f"{t} ({m}, {n})" for t, (m, n) in sorted(topics.items()))


def read_recording(
    path: str | os.PathLike[str],
    *,
    topics: TopicMap | None = None,
    joint_names: Sequence[str] | None = None,
    commanded: bool = True,
    time_range: tuple[int, int] | None = None,
) -> Recording:
    """Read a log into arrays.

    Args:
        path: an MCAP file, a rosbag2 folder (MCAP or sqlite3 storage, split bags) or a ROS 1
            ``.bag``.
        topics: where each stream is (defaults: the log contract).
        joint_names: the joints to keep, in this column order (default: all, in log order).
        commanded: also decode the commanded torques (False skips them: on long logs they are a
            copy of the joint streams that the analysis needs only when there is no effort).
        time_range: (start, stop) log times [ns]: read only the messages in between, from an
            indexed MCAP file (see :func:`open_log`); the metadata, the URDF and the truth are
            read whole.

    Returns:
        the recording; what was noticed and is still usable is in ``Recording.warnings``.

    Raises:
        RecordingError: unreadable or damaged file, a required topic missing, joints missing,
            too many NaNs, ambiguous stamps.
        SchemaError: a needed topic has an unknown encoding, type or layout.
    """
    topics = topics or TopicMap()
    source = open_log(path, time_range=time_range)
    decoders: dict[int, ChannelDecoder] = {}
    strings: dict[int, bytes] = {}
    counts: dict[int, int] = {}
    for batch in source.batches:
        ids, n = np.unique(batch.channel, return_counts=True)
        by_channel = np.argsort(batch.channel, kind="stable")
        offset = 0
        for cid, k in zip(ids.tolist(), n.tolist(), strict=True):
            rows = by_channel[offset : offset + k]
            offset += k
            counts[cid] = counts.get(cid, 0) + k
            info = source.channels.get(cid)
            if info is None:
                continue
            if info.topic == topics.robot_description and cid not in strings:
                if info.deserialize is not None:
                    strings[cid] = batch.payload(int(rows[0]))
                continue
            expected = _expected_type(info, topics)
            if expected is None or (not commanded and info.topic == topics.commanded):
                continue
            decoder = decoders.get(cid)
            if decoder is None:
                decoder = decoders[cid] = _decoder(info, expected)
            try:
                decoder.add(batch, rows)
            except Exception as err:  # rosbags' deserializers on a malformed payload
                raise SchemaError(
                    f"{path}: a {info.msgtype} message on {info.topic!r} cannot be decoded "
                    f"({type(err).__name__}: {err}); the log is damaged or mislabelled",
                    path=str(path),
                ) from err
    present = {info.topic: (info.msgtype, 0) for info in source.channels.values()}
    for cid, info in source.channels.items():
        present[info.topic] = (info.msgtype, present[info.topic][1] + counts.get(cid, 0))
    missing = [t for t in topics.required() if present.get(t, ("", 0))[1] == 0]
    if missing:
        damage = f"; while reading: {source.warnings[0]}" if source.warnings else ""
        raise RecordingError(
            f"{path}: required topic(s) {', '.join(missing)} missing or empty; "
            f"{_describe(present)}; remap it (`topics` KEY=/topic){damage}",
            path=str(path),
        )
    warnings = list(source.warnings)
    by_topic: dict[str, list[Group]] = {}
    for cid, decoder in decoders.items():
        by_topic.setdefault(source.channels[cid].topic, []).extend(decoder.finish())

    # Each stream's groups are released as soon as it is assembled, so that the decoded parts
    # and the assembled arrays of all streams never coexist.
    joints = _joints(topics.joints, by_topic, warnings)
    if joint_names is not None:
        joints = _select(joints, joint_names, path)
    commanded_samples = None
    if topics.commanded in by_topic:
        commanded_samples = _joints((topics.commanded,), by_topic, warnings)
        if joint_names is not None:
            commanded_samples = _select(commanded_samples, joint_names, path)
    metadata = checked_metadata(source.metadata.get(schema.METADATA_NAME, {}), warnings)
    urdf = _urdf(source, strings)
    if schema.URDF_ATTACHMENT_NAME in source.damaged_attachments:
        warnings.append(
            f"{path}: the {schema.URDF_ATTACHMENT_NAME} attachment is damaged; "
            + (f"the robot description comes from {topics.robot_description} instead"
               if urdf is not None else "the log has no other robot description: give the URDF")
        )
    return Recording(
        joints=joints,
        imu=_imu(topics.imu, by_topic.get(topics.imu, []), warnings),
        contacts={
            t[len(topics.contacts_prefix) :]: _wrench(t, groups, warnings)
            for t, groups in sorted(by_topic.items())
            if t.startswith(topics.contacts_prefix)
        },
        commanded=commanded_samples,
        base_pose=_pose(
            topics.tf, by_topic.get(topics.tf, []), metadata.get(schema.META_BASE_LINK), warnings
        ),
        urdf=urdf,
        metadata=dict(metadata),
        truth=checked_truth(source.metadata.get(schema.TRUTH_METADATA_NAME), warnings),
        source=str(path),
        warnings=tuple(warnings),
    )


def _expected_type(info: ChannelInfo, topics: TopicMap) -> str | None:
    """The message type legid expects on this channel's topic, or None if it is not used."""
    if info.topic in topics.joints or info.topic == topics.commanded:
        return schema.JOINT_STATE_TYPE
    if info.topic == topics.imu:
        return schema.IMU_TYPE
    if info.topic == topics.tf:
        return schema.TF_MESSAGE_TYPE
    if info.topic.startswith(topics.contacts_prefix) and info.msgtype == schema.WRENCH_STAMPED_TYPE:
        return schema.WRENCH_STAMPED_TYPE
    return None


def _decoder(info: ChannelInfo, expected: str) -> ChannelDecoder:
    if info.deserialize is None:
        raise SchemaError(f"topic {info.topic!r} cannot be decoded: {info.problem}")
    if info.msgtype != expected:
        raise SchemaError(
            f"topic {info.topic!r} has type {info.msgtype!r}, expected {expected!r}; "
            "remap the topic (`topics` KEY=/topic)"
        )
    return ChannelDecoder(info, KINDS[expected])


def _merged(groups: list[Group]) -> dict[object, Group]:
    """Groups of one topic with equal keys (split bags) concatenated in file order."""
    out: dict[object, Group] = {}
    for g in groups:
        if g.key in out:
            h = out[g.key]
            h.stamp_ns = np.concatenate([h.stamp_ns, g.stamp_ns])
            h.log_time_ns = np.concatenate([h.log_time_ns, g.log_time_ns])
            h.values = {k: np.concatenate([h.values[k], g.values[k]]) for k in h.values}
        else:
            out[g.key] = g
    return out


def _joints(
    joint_topics: Sequence[str], by_topic: dict[str, list[Group]], warnings: list[str]
) -> JointSamples:
    parts = []
    for topic in joint_topics:
        for group in _merged(by_topic.pop(topic, [])).values():
            parts.append((topic, joint_group_samples(topic, group, warnings)))
    return merge_joint_groups(parts, warnings)


def _select(joints: JointSamples, names: Sequence[str], path: object) -> JointSamples:
    index = {n: i for i, n in enumerate(joints.names)}
    unknown = [n for n in names if n not in index]
    if unknown:
        raise RecordingError(
            f"{path}: joints {unknown} are not in the log; it has {list(joints.names)}"
        )
    cols = [index[n] for n in names]
    return JointSamples(
        joints.t_ns,
        tuple(names),
        joints.position[:, cols],
        None if joints.velocity is None else joints.velocity[:, cols],
        None if joints.effort is None else joints.effort[:, cols],
    )


def _single(topic: str, groups: list[Group], what: str, warnings: list[str]) -> Group | None:
    merged = list(_merged(groups).values())
    if not merged:
        return None
    if len(merged) > 1:
        warnings.append(
            f"{topic}: {what} changes ({[g.key for g in merged]}); using {merged[0].key!r}"
        )
    return merged[0]


def _imu(topic: str, groups: list[Group], warnings: list[str]) -> ImuSamples | None:
    group = _single(topic, groups, "frame_id", warnings)
    if group is None:
        return None
    order = clean_stamps(topic, group, warnings)
    v = {k: a[order] for k, a in group.values.items()}
    # REP 145: orientation_covariance[0] = -1 means "no orientation estimate".
    has_orientation = not np.all(v[cdr.ORIENTATION_COV][:, 0] == -1.0) and np.any(
        v[cdr.ORIENTATION] != 0.0
    )
    fields, keep = drop_nonfinite(
        topic,
        {
            cdr.ANGULAR_VELOCITY: v[cdr.ANGULAR_VELOCITY],
            cdr.LINEAR_ACCELERATION: v[cdr.LINEAR_ACCELERATION],
            cdr.ORIENTATION: v[cdr.ORIENTATION] if has_orientation else None,
        },
        (cdr.ANGULAR_VELOCITY, cdr.LINEAR_ACCELERATION),
        warnings,
    )
    t = group.stamp_ns[order][keep]
    report_gaps(topic, t, warnings)
    gyro, accel = fields[cdr.ANGULAR_VELOCITY], fields[cdr.LINEAR_ACCELERATION]
    assert gyro is not None and accel is not None
    return ImuSamples(t, str(group.key), fields[cdr.ORIENTATION], gyro, accel)


def _wrench(topic: str, groups: list[Group], warnings: list[str]) -> WrenchSamples:
    group = _single(topic, groups, "frame_id", warnings)
    assert group is not None
    order = clean_stamps(topic, group, warnings)
    fields, keep = drop_nonfinite(
        topic,
        {k: group.values[k][order] for k in (cdr.FORCE, cdr.TORQUE)},
        (cdr.FORCE, cdr.TORQUE),
        warnings,
    )
    force, torque = fields[cdr.FORCE], fields[cdr.TORQUE]
    assert force is not None and torque is not None
    return WrenchSamples(group.stamp_ns[order][keep], str(group.key), force, torque)


def _pose(
    topic: str, groups: list[Group], base_link: str | None, warnings: list[str]
) -> PoseSamples | None:
    merged = _merged(groups)
    if not merged:
        return None
    if base_link is not None:
        matching = [g for key, g in merged.items() if key[1] == base_link]  # type: ignore[index]
    else:
        matching = list(merged.values()) if len(merged) == 1 else []
    if not matching:
        warnings.append(
            f"{topic}: no single transform to the base link ({base_link or 'unknown'}); "
            "base pose not read"
        )
        return None
    group = matching[0]
    order = clean_stamps(topic, group, warnings)
    parent, child = group.key
    return PoseSamples(
        group.stamp_ns[order],
        parent,
        child,
        group.values[cdr.TRANSLATION][order],
        group.values[cdr.ROTATION][order],
    )


def _urdf(source: LogSource, strings: dict[int, bytes]) -> str | None:
    attachment = source.attachments.get(schema.URDF_ATTACHMENT_NAME)
    if attachment is not None:
        return attachment.decode("utf-8", errors="replace")
    for cid, raw in strings.items():
        deserialize = source.channels[cid].deserialize
        if deserialize is None:
            continue
        try:
            return str(deserialize(raw).data)
        except Exception as err:  # a damaged String payload
            raise SchemaError(f"robot description message cannot be decoded: {err}") from err
    return None
