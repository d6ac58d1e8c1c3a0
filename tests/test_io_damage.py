"""Damaged and hostile MCAP files: what is intact is read exactly, what is lost is said.

The logs are written by ``recorder.mcap_writer`` with small chunks (many chunks per log), then
damaged byte by byte here; the offsets come from ``mcap``'s own summary reader, never from the
code under test. Every sample a damaged read returns must be a true sample.
"""

from __future__ import annotations

import json
import os
import struct
import tracemalloc
import zlib
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

import recorder.mcap_writer as mcap_writer
from legid import schema
from legid.errors import LegidError, OptionError, RecordingError
from legid.io import TopicMap, read_recording
from legid.recording import ImuSamples, JointSamples, Recording
from legid.text_input import read_json_file

N = 4000
MS = 1_000_000
URDF = "<robot name='r'><link name='base'/></robot>"
FOOTER_BYTES = 9 + 20 + 8  # footer record and closing magic


class Log:
    """A multi-chunk log, its bytes, its truth and mcap's summary of it."""

    def __init__(self, path: Path) -> None:
        rng = np.random.default_rng(11)
        t = 10**9 + np.arange(N, dtype=np.int64) * MS
        self.joints = JointSamples(t, ("A", "B"), rng.normal(size=(N, 2)),
                                   rng.normal(size=(N, 2)), rng.normal(size=(N, 2)))
        imu = ImuSamples(t, "imu", None, rng.normal(size=(N, 3)), rng.normal(size=(N, 3)))
        chunk_size = mcap_writer._CHUNK_SIZE
        mcap_writer._CHUNK_SIZE = 32 * 1024
        try:
            mcap_writer.write_mcap(
                path, joints=self.joints, imu=imu, urdf=URDF, metadata={"k": "v"},
                truth={schema.TRUTH_PARAMETERS: json.dumps({"base.m": 2.0})},
            )
        finally:
            mcap_writer._CHUNK_SIZE = chunk_size
        self.path = path
        self.data = path.read_bytes()
        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None
        self.chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        self.attachment = summary.attachment_indexes[0]
        assert len(self.chunks) >= 10

    def write(self, tmp_path: Path, data: bytes | bytearray, name: str = "damaged") -> Path:
        out = tmp_path / f"{name}.mcap"
        out.write_bytes(bytes(data))
        return out


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> Log:
    return Log(tmp_path_factory.mktemp("damage") / "log.mcap")


def _true_samples(rec: Recording, truth: JointSamples) -> None:
    index = np.searchsorted(truth.t_ns, rec.joints.t_ns)
    assert np.all(index < len(truth.t_ns))
    assert np.array_equal(truth.t_ns[index], rec.joints.t_ns)
    assert np.array_equal(truth.position[index], rec.joints.position)
    assert rec.joints.effort is not None and truth.effort is not None
    assert np.array_equal(truth.effort[index], rec.joints.effort)


def _lost_exactly(rec: Recording, truth: JointSamples, start_ns: int, end_ns: int) -> None:
    """The read has every true sample except those logged in [start_ns, end_ns]."""
    _true_samples(rec, truth)
    expected = truth.t_ns[(truth.t_ns < start_ns) | (truth.t_ns > end_ns)]
    assert np.array_equal(rec.joints.t_ns, expected)


def _seconds(log: Log, t_ns: int) -> str:
    return f"{(t_ns - log.chunks[0].message_start_time) * 1e-9:.3f}"


def test_a_zeroed_chunk_is_skipped_and_its_time_range_reported(log: Log, tmp_path: Path) -> None:
    """It was reported "truncated" and everything after it dropped, with no error."""
    chunk = log.chunks[len(log.chunks) // 2]
    data = bytearray(log.data)
    data[chunk.chunk_start_offset : chunk.chunk_start_offset + chunk.chunk_length] = bytes(
        chunk.chunk_length)
    rec = read_recording(log.write(tmp_path, data))
    _lost_exactly(rec, log.joints, chunk.message_start_time, chunk.message_end_time)
    lost = [w for w in rec.warnings if "damaged chunk(s) skipped" in w]
    assert len(lost) == 1
    span = f"{_seconds(log, chunk.message_start_time)}–{_seconds(log, chunk.message_end_time)} s"
    assert span in lost[0] and "a gap in every stream" in lost[0]
    assert any("/joint_states: 1 gaps" in w for w in rec.warnings)
    assert rec.urdf == URDF and rec.truth == {"base.m": 2.0}


def test_a_chunk_with_a_bad_crc_is_skipped(log: Log, tmp_path: Path) -> None:
    chunk = log.chunks[3]
    data = bytearray(log.data)
    data[chunk.chunk_start_offset + chunk.chunk_length - 40] ^= 0x10  # inside the zstd data
    rec = read_recording(log.write(tmp_path, data))
    _lost_exactly(rec, log.joints, chunk.message_start_time, chunk.message_end_time)
    assert any("1 damaged chunk(s) skipped" in w for w in rec.warnings)


@pytest.mark.parametrize("cut", [1, 5, 20, FOOTER_BYTES + 9])
def test_files_cut_in_their_last_records_are_read_whole(
    log: Log, tmp_path: Path, cut: int
) -> None:
    """Missing the last byte, cut inside the footer or the data-end record: every message is
    intact (it was "damaged after 9001 messages (unpack requires a buffer of 8 bytes)")."""
    rec = read_recording(log.write(tmp_path, log.data[:-cut]))
    assert np.array_equal(rec.joints.t_ns, log.joints.t_ns)
    _true_samples(rec, log.joints)
    assert rec.urdf == URDF and rec.truth == {"base.m": 2.0}
    assert len(rec.warnings) == 1


def test_a_file_cut_in_its_data_end_says_nothing_was_lost(log: Log, tmp_path: Path) -> None:
    data = log.data
    (summary_start,) = struct.unpack_from("<Q", data, len(data) - FOOTER_BYTES + 9)
    data_end = summary_start - 13  # the DataEnd record: opcode, length, crc
    assert data[data_end] == 0x0F
    rec = read_recording(log.write(tmp_path, data[: data_end + 5]))
    assert np.array_equal(rec.joints.t_ns, log.joints.t_ns)
    assert rec.warnings and "every message" in rec.warnings[0]


def test_a_2_62_record_length_is_damage_not_a_memory_error(log: Log, tmp_path: Path) -> None:
    chunk = log.chunks[5]
    data = bytearray(log.data)
    struct.pack_into("<Q", data, chunk.chunk_start_offset + 1, 2**62)
    rec = read_recording(log.write(tmp_path, data))
    _lost_exactly(rec, log.joints, chunk.message_start_time, chunk.message_end_time)
    # Inside the chunk record: its records' length, read by the mcap package as 2^62 bytes.
    data = bytearray(log.data)
    name_length_at = chunk.chunk_start_offset + 9 + 28
    (name_length,) = struct.unpack_from("<I", data, name_length_at)
    struct.pack_into("<Q", data, name_length_at + 4 + name_length, 2**62)
    rec = read_recording(log.write(tmp_path, data))
    _lost_exactly(rec, log.joints, chunk.message_start_time, chunk.message_end_time)
    assert any("overruns its record" in w for w in rec.warnings)


def _with_chunk_offset(data: bytes, which: int, offset: int) -> bytes:
    """The file with chunk index ``which``'s chunk_start_offset set, summary CRC redone."""
    out = bytearray(data)
    footer = len(out) - FOOTER_BYTES
    (start,) = struct.unpack_from("<Q", out, footer + 9)
    pos, k = start, 0
    while pos < footer:
        opcode, length = struct.unpack_from("<BQ", out, pos)
        if opcode == 0x08:
            if k == which:
                struct.pack_into("<Q", out, pos + 9 + 16, offset)
            k += 1
        pos += 9 + length
    crc = zlib.crc32(bytes(out[footer : footer + 25]), zlib.crc32(bytes(out[start:footer])))
    struct.pack_into("<I", out, footer + 25, crc)
    return bytes(out)


def test_a_2_62_chunk_offset_in_a_time_range_read(log: Log, tmp_path: Path) -> None:
    """The streamed analysis reads by time range through the chunk index (a MemoryError)."""
    chunk = log.chunks[2]
    path = log.write(tmp_path, _with_chunk_offset(log.data, 2, 2**62))
    start = log.chunks[0].message_start_time
    stop = log.chunks[4].message_end_time
    rec = read_recording(path, time_range=(start, stop))
    inside = log.joints.t_ns[log.joints.t_ns <= stop]
    expected = inside[(inside < chunk.message_start_time) | (inside > chunk.message_end_time)]
    assert np.array_equal(rec.joints.t_ns, expected)
    _true_samples(rec, log.joints)
    assert any("is damaged" in w and "a gap in every stream" in w for w in rec.warnings)


def _mcap(*records: bytes) -> bytes:
    """A minimal MCAP file: header, the records, data end, an empty footer."""
    def record(opcode: int, body: bytes) -> bytes:
        return struct.pack("<BQ", opcode, len(body)) + body

    def text(s: str) -> bytes:
        return struct.pack("<I", len(s)) + s.encode()

    magic = b"\x89MCAP0\r\n"
    return (magic + record(1, text("ros2") + text("test")) + b"".join(records)
            + record(15, bytes(4)) + record(2, bytes(20)) + magic)


def _chunk(compression: str, data: bytes, declared: int) -> bytes:
    name = struct.pack("<I", len(compression)) + compression.encode()
    body = struct.pack("<QQQI", 0, 0, declared, 0) + name + struct.pack("<Q", len(data)) + data
    return struct.pack("<BQ", 6, len(body)) + body


BOMB = 64 * 2**20  # [bytes] what the chunks below expand to


def _zstd_bomb(content_size: bool) -> bytes:
    import zstandard

    compressor = zstandard.ZstdCompressor(write_content_size=content_size)
    stream = compressor.compressobj(size=BOMB if content_size else -1)
    return b"".join(stream.compress(bytes(2**20)) for _ in range(BOMB // 2**20)) + stream.flush()


def _lz4_bomb() -> bytes:
    import lz4.frame

    compressor = lz4.frame.LZ4FrameCompressor()
    parts = [compressor.begin()]
    parts += [compressor.compress(bytes(2**20)) for _ in range(BOMB // 2**20)]
    return b"".join([*parts, compressor.flush()])


@pytest.mark.parametrize(
    ("compression", "make"),
    [("zstd", lambda: _zstd_bomb(True)), ("zstd", lambda: _zstd_bomb(False)),
     ("lz4", _lz4_bomb)],
    ids=["zstd-sized", "zstd-unsized", "lz4"],
)
def test_decompression_is_bounded_by_the_declared_size(
    tmp_path: Path, compression: str, make: object
) -> None:
    """A small chunk that declares 1000 bytes but expands to 64 MB: memory stays small."""
    payload = make()  # type: ignore[operator]
    assert len(payload) < BOMB // 50
    path = tmp_path / "bomb.mcap"
    path.write_bytes(_mcap(_chunk(compression, payload, 1000)))
    tracemalloc.start()
    try:
        with pytest.raises(RecordingError, match="damaged chunk"):
            read_recording(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < BOMB // 8


def test_a_chunk_declaring_more_than_the_cap_is_not_decompressed(tmp_path: Path) -> None:
    path = tmp_path / "huge.mcap"
    path.write_bytes(_mcap(_chunk("zstd", _zstd_bomb(False), 2**40)))
    with pytest.raises(RecordingError, match="more than legid's limit"):
        read_recording(path)


def test_a_flipped_byte_in_the_urdf_attachment_is_caught(log: Log, tmp_path: Path) -> None:
    """The attachment CRC was not checked: a flipped byte silently changed the URDF."""
    data = bytearray(log.data)
    attachment = log.attachment
    data[attachment.offset + attachment.length - 10] ^= 0x04  # inside the URDF text
    rec = read_recording(log.write(tmp_path, data))
    assert rec.urdf == URDF  # from /robot_description, which the recorder also writes
    assert any("robot.urdf" in w and "CRC mismatch" in w for w in rec.warnings)
    assert any("comes from /robot_description instead" in w for w in rec.warnings)
    assert np.array_equal(rec.joints.t_ns, log.joints.t_ns)


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        (schema.META_LIMBS, '{"LF": 5}', "legid.limbs = '{\"LF\": 5}' is not a JSON object"),
        (schema.META_LIMBS, "[1, 2]", "limbs are discovered from the URDF"),
        (schema.META_LIMBS, "{not json", "is not a JSON object of joint-name lists"),
        (schema.META_FRICTION_MODEL, '["fv", "zz"]', "is not a JSON list of fv, fc, fo, ia"),
    ],
)
def test_metadata_of_the_wrong_shape_is_dropped_with_a_warning(
    tmp_path: Path, key: str, value: str, fragment: str
) -> None:
    t = 10**9 + np.arange(10, dtype=np.int64) * MS
    joints = JointSamples(t, ("A",), np.zeros((10, 1)), None, None)
    path = tmp_path / "meta.mcap"
    mcap_writer.write_mcap(path, joints=joints, imu=None, urdf=URDF,
                           metadata={key: value, "robot": "r"})
    rec = read_recording(path)
    assert key not in rec.metadata and rec.metadata["robot"] == "r"
    assert any(fragment in w for w in rec.warnings)


@pytest.mark.parametrize("value", ["{not json", '{"base.m": "heavy"}', '{"base.m": NaN}', "[1]"])
def test_a_bad_truth_record_is_dropped_not_fatal(tmp_path: Path, value: str) -> None:
    t = 10**9 + np.arange(10, dtype=np.int64) * MS
    joints = JointSamples(t, ("A",), np.zeros((10, 1)), None, None)
    path = tmp_path / "truth.mcap"
    mcap_writer.write_mcap(path, joints=joints, imu=None, urdf=URDF, metadata={},
                           truth={schema.TRUTH_PARAMETERS: value})
    rec = read_recording(path)
    assert rec.truth is None and len(rec.joints.t_ns) == 10
    assert any("the truth is not used" in w for w in rec.warnings)


def test_flipped_bits_in_a_multi_chunk_log_never_give_wrong_samples(
    log: Log, tmp_path: Path
) -> None:
    rng = np.random.default_rng(5)
    for pos in rng.integers(8, len(log.data) - 8, 30).tolist():
        data = bytearray(log.data)
        data[pos] ^= 1 << int(rng.integers(0, 8))
        try:
            rec = read_recording(log.write(tmp_path, data))
        except LegidError as err:
            assert "\n" not in str(err)
            continue
        _true_samples(rec, log.joints)


def test_a_fifo_is_refused_as_a_log_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "log.mcap"
    os.mkfifo(fifo)
    with pytest.raises(RecordingError, match="not a regular file or a folder"):
        read_recording(fifo)


@pytest.mark.parametrize(
    ("content", "fragment"),
    [(b"imu = '/a'\x00\x01", "is a binary file"), ("imu = '/é'".encode("latin-1"), "not UTF-8"),
     (b"imu = ", "is not valid TOML")],
)
def test_topic_files_that_are_not_toml_text_are_option_errors(
    tmp_path: Path, content: bytes, fragment: str
) -> None:
    path = tmp_path / "topics.toml"
    path.write_bytes(content)
    with pytest.raises(OptionError, match=fragment) as info:
        TopicMap.from_file(path)
    assert info.value.option == "topics_file"
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(OptionError, match="not a regular file"):
        TopicMap.from_file(fifo)


@pytest.mark.parametrize(
    ("content", "fragment"),
    [(b"\x1f\x8b\x08\x00\x00\x00", "is a binary file"), (b'{"limbs": ', "invalid JSON"),
     (b"\xff\xfe{}", "is not UTF-8 text")],
)
def test_json_inputs_that_are_not_json_text_are_option_errors(
    tmp_path: Path, content: bytes, fragment: str
) -> None:
    path = tmp_path / "params.json"
    path.write_bytes(content)
    with pytest.raises(OptionError, match=fragment) as info:
        read_json_file(path, option="params", what="a legid-analyze --json file")
    assert info.value.option == "params"
    with pytest.raises(OptionError, match="cannot be read"):
        read_json_file(tmp_path / "none.json", option="params", what="a JSON file")


def test_the_analysis_sees_a_lost_chunk_as_a_gap(tmp_path: Path) -> None:
    """End to end: a zeroed chunk in the middle of a real recording is a gap the signal stage
    refuses by name, never a silently shorter log (it was read as "truncated", exit 0)."""
    from legid.errors import SignalError
    from legid.pipeline import analyze

    shipped = Path(__file__).resolve().parents[1] / "recordings" / "paper16_hang.mcap"
    rec = read_recording(shipped)
    path = tmp_path / "rechunked.mcap"
    chunk_size = mcap_writer._CHUNK_SIZE
    mcap_writer._CHUNK_SIZE = 128 * 1024
    try:
        assert rec.urdf is not None
        mcap_writer.write_mcap(path, joints=rec.joints, imu=rec.imu, urdf=rec.urdf,
                               metadata=dict(rec.metadata))
    finally:
        mcap_writer._CHUNK_SIZE = chunk_size
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    chunk = chunks[len(chunks) // 2]
    data = bytearray(path.read_bytes())
    data[chunk.chunk_start_offset : chunk.chunk_start_offset + chunk.chunk_length] = bytes(
        chunk.chunk_length)
    path.write_bytes(bytes(data))
    gap_ms = (chunk.message_end_time - chunk.message_start_time) * 1e-6
    with pytest.raises(SignalError, match=r"joint_states has a gap of (\d+)\.\d+ ms") as info:
        analyze(path)
    assert abs(float(str(info.value).split("gap of ")[1].split(" ms")[0]) - gap_ms) <= 2.0
    assert "the reader: " in str(info.value) and "damaged" in str(info.value)  # the cause
