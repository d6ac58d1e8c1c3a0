"""Decode throughput and peak memory: legid.io vs per-message rosbags ``deserialize_cdr``.

Writes a 16-joint JointState + Imu recording at 1 kHz with ``recorder.mcap_writer`` (60 s, or
10 s with ``--quick``), then reads it side by side in one run:

- *baseline*: ``mcap`` ``iter_messages`` + rosbags ``deserialize_cdr`` per message, values
  copied into preallocated arrays (the straightforward reader);
- *legid*: ``legid.io.read_recording`` (vectorized CDR over chunk buffers).

Prints a Markdown section with messages per second, the speed-up, and tracemalloc peaks next to
the size of the output arrays.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore

from legid.io import read_recording
from legid.recording import ImuSamples, JointSamples
from recorder.mcap_writer import write_mcap

N_JOINTS = 16
RATE_HZ = 1000


def make_log(path: Path, duration_s: float) -> int:
    """Write the benchmark log; returns the number of sensor messages."""
    n = int(duration_s * RATE_HZ)
    t = np.arange(n, dtype=np.int64) * (1_000_000_000 // RATE_HZ)
    s = t * 1e-9
    rng = np.random.default_rng(0)
    phase = rng.uniform(0, 2 * np.pi, N_JOINTS)
    freq = rng.uniform(0.2, 3.0, N_JOINTS)
    q = np.sin(2 * np.pi * freq * s[:, None] + phase) + 1e-4 * rng.standard_normal((n, N_JOINTS))
    joints = JointSamples(
        t,
        tuple(f"J{j:02d}" for j in range(N_JOINTS)),
        q,
        np.gradient(q, s, axis=0),
        rng.standard_normal((n, N_JOINTS)),
    )
    imu = ImuSamples(
        t + 250_000,
        "imu_link",
        np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
        1e-2 * rng.standard_normal((n, 3)),
        np.array([0.0, 0.0, 9.81]) + 1e-2 * rng.standard_normal((n, 3)),
    )
    write_mcap(path, joints=joints, imu=imu, urdf="<robot name='bench'/>", metadata={})
    return 2 * n


def baseline(path: Path) -> dict[str, np.ndarray]:
    """Per-message decoding: the reference the issue's target is measured against."""
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    counts = summary.statistics.channel_message_counts
    topic_of = {c.id: c.topic for c in summary.channels.values()}
    n_j = next(counts[c] for c in counts if topic_of[c] == "/joint_states")
    n_i = next(counts[c] for c in counts if topic_of[c] == "/imu/data")
    out = {
        "t_joint": np.empty(n_j, np.int64),
        "q": np.empty((n_j, N_JOINTS)),
        "qd": np.empty((n_j, N_JOINTS)),
        "tau": np.empty((n_j, N_JOINTS)),
        "t_imu": np.empty(n_i, np.int64),
        "gyro": np.empty((n_i, 3)),
        "acc": np.empty((n_i, 3)),
    }
    j = i = 0
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.topic == "/joint_states":
                m: Any = typestore.deserialize_cdr(message.data, schema.name)
                out["t_joint"][j] = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                out["q"][j], out["qd"][j], out["tau"][j] = m.position, m.velocity, m.effort
                j += 1
            elif channel.topic == "/imu/data":
                m = typestore.deserialize_cdr(message.data, schema.name)
                out["t_imu"][i] = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                w, a = m.angular_velocity, m.linear_acceleration
                out["gyro"][i] = (w.x, w.y, w.z)
                out["acc"][i] = (a.x, a.y, a.z)
                i += 1
    return out


def measure(fn: Callable[[], Any]) -> tuple[float, int, Any]:
    """(wall time [s], tracemalloc peak [bytes], result); the time is taken without tracing."""
    start = time.perf_counter()
    result = fn()
    elapsed = time.perf_counter() - start
    del result
    tracemalloc.start()
    result = fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return elapsed, peak, result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10 s log instead of 60 s")
    args = parser.parse_args(argv)
    duration = 10.0 if args.quick else 60.0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        start = time.perf_counter()
        n_msg = make_log(path, duration)
        t_write = time.perf_counter() - start
        size_mb = path.stat().st_size / 1e6
        t_base, peak_base, ref = measure(lambda: baseline(path))
        t_ours, peak_ours, rec = measure(lambda: read_recording(path))
    # Same numbers from both readers (the benchmark is void otherwise).
    assert np.array_equal(ref["q"], rec.joints.position)
    assert np.array_equal(ref["acc"], rec.imu.linear_acceleration)
    out_bytes = sum(a.nbytes for a in ref.values())
    print(f"## Decode benchmark ({duration:.0f} s, {N_JOINTS} joints, {RATE_HZ} Hz)\n")
    print(
        f"Log: {n_msg} messages (JointState + Imu), {size_mb:.1f} MB zstd; "
        f"written in {t_write:.2f} s ({n_msg / t_write / 1e3:.0f} k msg/s).\n"
    )
    print("| reader | time [s] | k msg/s | peak memory [MB] | peak / output arrays |")
    print("|---|---|---|---|---|")
    for name, t, peak in (
        ("per-message rosbags deserialize_cdr", t_base, peak_base),
        ("legid.io.read_recording", t_ours, peak_ours),
    ):
        print(
            f"| {name} | {t:.2f} | {n_msg / t / 1e3:.0f} | {peak / 1e6:.1f} | "
            f"{peak / out_bytes:.2f} |"
        )
    print(f"\nSpeed-up: **{t_base / t_ours:.1f}×**; output arrays {out_bytes / 1e6:.1f} MB.")


if __name__ == "__main__":
    main()
