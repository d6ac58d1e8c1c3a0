"""Trajectory files: CSV (time, then q, q̇, q̈ per joint) and a ROS 2 MCAP with one
``trajectory_msgs/msg/JointTrajectory`` (what a ROS controller takes), plus their reader.

CSV header: ``time_s`` then ``<joint>.position,<joint>.velocity,<joint>.acceleration`` per joint
[s, rad, rad/s, rad/s²], 12 significant digits. The MCAP holds one message on
:data:`TRAJECTORY_TOPIC` whose points carry positions, velocities, accelerations and
``time_from_start``; the design summary is its ``legid.excitation`` metadata record.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from legid.errors import RecordingError
from legid.excitation.plan import Trajectory

FloatArray = NDArray[np.float64]

TRAJECTORY_TOPIC = "/excitation/joint_trajectory"
TRAJECTORY_TYPE = "trajectory_msgs/msg/JointTrajectory"
_FIELDS = ("position", "velocity", "acceleration")
_MAX_CSV_BYTES = 2**31  # a trajectory file larger than this is not one legid wrote


def csv_text(trajectory: Trajectory) -> str:
    """The CSV of a trajectory."""
    header = ["time_s"] + [f"{j}.{f}" for j in trajectory.joint_names for f in _FIELDS]
    data = np.stack([trajectory.q, trajectory.dq, trajectory.ddq], axis=2).reshape(
        trajectory.t_s.size, -1)
    buffer = io.StringIO()
    np.savetxt(buffer, np.column_stack([trajectory.t_s, data]), fmt="%.12g", delimiter=",",
               header=",".join(header), comments="")
    return buffer.getvalue()


def write_mcap_file(trajectory: Trajectory, path: Path, summary: dict[str, Any]) -> None:
    """Write the trajectory as one JointTrajectory message to the MCAP file ``path``."""
    from mcap.writer import CompressionType, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    Duration = types["builtin_interfaces/msg/Duration"]
    Point = types["trajectory_msgs/msg/JointTrajectoryPoint"]
    Header = types["std_msgs/msg/Header"]
    Time = types["builtin_interfaces/msg/Time"]
    empty = np.zeros(0)
    points = []
    for k, t in enumerate(trajectory.t_s):
        ns = round(float(t) * 1e9)
        points.append(Point(positions=trajectory.q[k].copy(), velocities=trajectory.dq[k].copy(),
                            accelerations=trajectory.ddq[k].copy(), effort=empty,
                            time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9)))
    message = types[TRAJECTORY_TYPE](
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""),
        joint_names=list(trajectory.joint_names), points=points)
    payload = store.serialize_cdr(message, TRAJECTORY_TYPE)
    with open(path, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="legid-excite")
        schema = writer.register_schema(
            name=TRAJECTORY_TYPE, encoding="ros2msg",
            data=store.generate_msgdef(TRAJECTORY_TYPE, ros_version=2)[0].encode())
        channel = writer.register_channel(topic=TRAJECTORY_TOPIC, message_encoding="cdr",
                                          schema_id=schema, metadata={})
        writer.add_message(channel, log_time=0, publish_time=0, data=bytes(payload), sequence=0)
        writer.add_metadata("legid.excitation", {"summary": json.dumps(summary)})
        writer.finish()  # type: ignore[no-untyped-call]


def read_trajectory(path: str | os.PathLike[str]) -> Trajectory:
    """A trajectory from a CSV or MCAP file this module wrote (or one of the same form).

    Raises:
        RecordingError: unreadable, or not such a file (one line: what was expected, found).
    """
    p = Path(path)
    if not p.is_file():
        raise RecordingError(f"{p}: no such trajectory file; give a .csv or .mcap that "
                             "legid-excite wrote", path=str(p))
    with open(p, "rb") as stream:
        magic = stream.read(8)
    if magic.startswith(b"\x89MCAP"):
        return _read_mcap(p)
    return _read_csv(p)


def _read_csv(path: Path) -> Trajectory:
    if path.stat().st_size > _MAX_CSV_BYTES:
        raise RecordingError(f"{path}: {path.stat().st_size} bytes is too large for a "
                             "trajectory CSV", path=str(path))
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise RecordingError(f"{path}: not a UTF-8 text trajectory CSV ({err}); give the .csv "
                             "or .mcap legid-excite wrote", path=str(path)) from err
    lines = text.splitlines()
    header = lines[0].split(",") if lines else []
    if (not header or header[0].strip() != "time_s" or (len(header) - 1) % 3 != 0
            or len(header) < 4):
        raise RecordingError(
            f"{path}: expected a CSV header 'time_s,<joint>.position,<joint>.velocity,"
            f"<joint>.acceleration,...', found {(lines[0] if lines else '')[:60]!r}",
            path=str(path))
    names = []
    for k in range(1, len(header), 3):
        cols = [c.strip() for c in header[k:k + 3]]
        joint = cols[0].rsplit(".", 1)[0]
        if cols != [f"{joint}.{f}" for f in _FIELDS]:
            raise RecordingError(f"{path}: expected columns {joint}.position, .velocity, "
                                 f".acceleration, found {', '.join(cols)}", path=str(path))
        names.append(joint)
    try:
        data = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
    except ValueError as err:
        raise RecordingError(f"{path}: a row is not {len(header)} numbers ({err}); give the "
                             "CSV legid-excite wrote", path=str(path)) from err
    if data.shape[1] != len(header):
        raise RecordingError(f"{path}: expected {len(header)} columns per row, found "
                             f"{data.shape[1]}", path=str(path))
    triples = data[:, 1:].reshape(data.shape[0], len(names), 3)
    return _checked(path, data[:, 0], tuple(names), triples[..., 0], triples[..., 1],
                    triples[..., 2])


def _read_mcap(path: Path) -> Trajectory:
    from legid.io.mcap_reader import open_mcap

    source = open_mcap(path)
    message = None
    for batch in source.batches:
        for i in range(len(batch.channel)):
            info = source.channels.get(int(batch.channel[i]))
            if info is not None and info.msgtype == TRAJECTORY_TYPE and info.deserialize:
                message = info.deserialize(batch.payload(i))
                break
        if message is not None:
            break
    if message is None:
        raise RecordingError(f"{path}: no {TRAJECTORY_TYPE} message; give the .mcap "
                             "legid-excite wrote (or its .csv)", path=str(path))
    points = list(message.points)
    names = tuple(str(n) for n in message.joint_names)
    try:
        t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in points])
        q, dq, ddq = (np.array([getattr(p, f) for p in points], dtype=np.float64).reshape(
            len(points), len(names)) for f in ("positions", "velocities", "accelerations"))
    except ValueError as err:
        raise RecordingError(f"{path}: every point needs {len(names)} positions, velocities "
                             "and accelerations", path=str(path)) from err
    return _checked(path, t, names, q, dq, ddq)


def _checked(path: Path, t: FloatArray, names: tuple[str, ...], q: FloatArray, dq: FloatArray,
             ddq: FloatArray) -> Trajectory:
    if t.size < 2 or not np.all(np.diff(t) > 0):
        raise RecordingError(f"{path}: expected at least 2 points with increasing times, found "
                             f"{t.size}", path=str(path))
    if len(set(names)) != len(names):
        raise RecordingError(f"{path}: a joint is named twice", path=str(path))
    if not all(np.all(np.isfinite(a)) for a in (t, q, dq, ddq)):
        raise RecordingError(f"{path}: the trajectory has NaN or infinite values",
                             path=str(path))
    return Trajectory(t - t[0], names, q, dq, ddq)
