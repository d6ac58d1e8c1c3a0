"""What legid-analyze prints: tables that fit the width, units, digits that show the value,
the decoupling as used (issue 19 items 6 and 10)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

import legid
from legid.analysis import Analysis, LimbAnalysis
from legid.cli import run
from legid.json_output import to_document
from legid.labels import parameter_unit, significant
from legid.schema import INERTIAL_PARAMETER_SUFFIXES, JOINT_PARAMETER_SUFFIXES
from legid.terminal import format_limb, format_setup, format_summary

ANSI = re.compile(r"\x1b\[[0-9;]*m")


@pytest.fixture(scope="module")
def analysis(short_hang: Path) -> Analysis:
    return legid.analyze(short_hang, legid.AnalysisOptions(limbs=("LF",)))


def without_topic(source: Path, target: Path, topic: str) -> None:
    """Copy an MCAP log without ``topic`` (schemas, channels, messages, attachments, metadata)."""
    with source.open("rb") as f_in, target.open("wb") as f_out:
        reader = make_reader(f_in)
        header = reader.get_header()
        writer = Writer(f_out)
        writer.start(profile=header.profile, library=header.library)
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages():
            if channel.topic == topic:
                continue
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                            schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding,
                    schemas.get(channel.schema_id, 0), channel.metadata)
            writer.add_message(channels[channel.id], message.log_time, message.data,
                               message.publish_time, message.sequence)
        for attachment in reader.iter_attachments():
            writer.add_attachment(attachment.create_time, attachment.log_time, attachment.name,
                                  attachment.media_type, attachment.data)
        for metadata in reader.iter_metadata():
            writer.add_metadata(metadata.name, metadata.metadata)
        writer.finish()


@pytest.mark.parametrize("width", [70, 80, 120, 200])
def test_tables_fit_the_width(analysis: Analysis, width: int) -> None:
    text = format_limb(analysis.limbs["LF"], width=width)
    assert max(len(line) for line in text.splitlines()) <= width
    assert max(len(line) for line in format_setup(analysis.setup, width=width).splitlines()
               ) <= width
    # every method appears, in some part of the table
    for method in analysis.options.methods:
        assert f"{method} ± σ" in text


def test_wide_prints_every_expression_whole(analysis: Analysis) -> None:
    limb = analysis.limbs["LF"]
    wide = format_limb(limb, wide=True)
    for expression in limb.base.expressions():
        assert expression in wide
    assert "…" not in wide
    header = next(line for line in wide.splitlines() if line.lstrip().startswith("param"))
    assert all(f"{m} ± σ" in header for m in analysis.options.methods)


def test_units_follow_the_parameter_kind(analysis: Analysis) -> None:
    expected = {"m": "kg", "mc_x": "kg·m", "I_xy": "kg·m²", "I_zz": "kg·m²",
                "fv": "N·m·s/rad", "fc": "N·m", "fo": "N·m", "ia": "kg·m²"}
    for suffix in (*INERTIAL_PARAMETER_SUFFIXES, *JOINT_PARAMETER_SUFFIXES):
        if suffix in expected:
            assert parameter_unit(f"LF_X.{suffix}") == expected[suffix]
    limb = analysis.limbs["LF"]
    text = format_limb(limb, wide=True)
    rows = {line.split()[0]: line for line in text.splitlines()
            if line.strip()[:1] == "b" and line.split()[0][1:].isdigit()}
    for name, expression in zip(limb.base.names, limb.base.expressions(), strict=True):
        lead = expression.split(" ")[0].lstrip("-")
        kind = lead.rsplit(".", 1)[1]
        unit = expected.get(kind, "kg·m²" if kind.startswith("I_") else "kg·m")
        assert f" {unit} " in rows[name], (name, expression, rows[name])


def test_small_values_keep_their_digits(analysis: Analysis) -> None:
    assert significant(1e-5, 2) == "1.0e-05"
    assert significant(0.99999) == "1.000"
    assert significant(-3.064e-4) == "-0.0003064"
    text = format_limb(analysis.limbs["LF"], width=200)
    holdout = text.split("held-out")[1]
    # ideal data: held-out errors of ~1e-5 N·m, which four decimals would print as 0.0000
    assert "0.0000 " not in holdout and "(0.00%)" not in holdout
    for method in analysis.options.methods:
        hold = analysis.limbs["LF"].methods[method].holdout_rms
        assert hold is not None
        assert significant(float(hold[0]), 2) in holdout


def test_best_estimate_marked(analysis: Analysis) -> None:
    limb = analysis.limbs["LF"]
    assert limb.true_values is not None
    plain = format_limb(limb, width=300)
    colored = format_limb(limb, width=300, color=True)
    marker = re.compile(r"±\S+\*")
    assert marker.search(plain) and "\x1b[1m" in colored
    assert not marker.search(ANSI.sub("", colored))
    for i, name in enumerate(limb.base.names):
        errors = {m: abs(float(limb.methods[m].result.estimates[i] - limb.true_values[i]))
                  for m in limb.methods}
        best = min(errors, key=errors.__getitem__)
        row = next(line for line in plain.splitlines() if line.split()[:1] == [name])
        cells = row.split("  ")
        marked = [c for c in cells if c.endswith("*")]
        assert len(marked) == 1
        assert significant(float(limb.methods[best].result.estimates[i])) in marked[0]


def test_a_log_without_imu_is_not_called_imu_decoupled(short_hang: Path, tmp_path: Path
                                                       ) -> None:
    no_imu = tmp_path / "no_imu.mcap"
    without_topic(short_hang, no_imu, "/imu/data")
    blind = legid.analyze(no_imu, legid.AnalysisOptions(limbs=("LF",), methods=("direct",)))
    assert not blind.setup.log.has_imu
    line = format_setup(blind.setup)
    assert "decoupling none (the log has no IMU" in line and "decoupling IMU" not in line
    assert to_document(blind)["options"]["use_imu"] is False


def test_no_imu_is_not_called_imu_decoupled(short_hang: Path) -> None:
    ablated = legid.analyze(short_hang, legid.AnalysisOptions(limbs=("LF",), methods=("direct",),
                                                              use_imu=False))
    assert "decoupling none (IMU ignored" in format_summary(ablated)
    assert to_document(ablated)["options"]["use_imu"] is False


def test_the_command_prints_the_header_first_and_no_bar_off_a_terminal(
        short_hang: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r.json"
    assert run([str(short_hang), "--limb", "LF", "--methods", "direct", "--json", str(out),
                "--no-rrd"]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    assert lines[0] == f"legid {legid.__version__}: {short_hang.name}"
    assert "decoupling IMU" in " ".join(text.split("limb LF")[0].split())
    assert "\x1b[" not in text and "\r" not in text  # no bar, no colour when not a TTY
    assert f"results: {out}" in text
    assert json.loads(out.read_text())["options"]["use_imu"] is True


def test_quiet_prints_nothing(short_hang: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run([str(short_hang), "--limb", "LF", "--methods", "direct", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


class _Terminal:
    """A text stream that says it is a terminal, and remembers what it held at each limb."""

    def __init__(self) -> None:
        import io

        self.buffer = io.StringIO()
        self.at_limb: list[str] = []

    def write(self, text: str) -> int:
        return self.buffer.write(text)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return True


def test_on_a_terminal_the_setup_comes_before_the_limbs_with_a_bar(short_hang: Path) -> None:
    from legid.command import OutputRequest, analyze_log
    from legid.live_output import LiveOutput

    stream = _Terminal()
    options = legid.AnalysisOptions(limbs=("LF", "RH"), methods=("direct",))
    with LiveOutput(stream=stream) as out:  # type: ignore[arg-type]
        out.start(str(short_hang))

        def limb(done: LimbAnalysis) -> None:
            stream.at_limb.append(stream.buffer.getvalue())
            out.limb(done)

        result = analyze_log(short_hang, options, OutputRequest(), on_setup=out.setup,
                             on_limb=limb, on_writing=out.writing)
        out.finish(result.analysis, result.contact_forces, [])
    first, second = stream.at_limb
    assert "decoupling IMU" in ANSI.sub("", first)  # the setup line before the first limb
    assert "limb LF" in ANSI.sub("", second) and "limb RH" not in ANSI.sub("", second)
    assert "identifying limbs" in first  # the bar
    text = ANSI.sub("", stream.buffer.getvalue())
    assert "limb RH" in text
