"""The static report: its figures exist and are real images, its Markdown links resolve, and
outputs are replaced only when that is safe."""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from legid import AnalysisOptions, analyze
from legid.analysis import Analysis
from legid.errors import UsageError
from legid.report import write_report

matplotlib_image = pytest.importorskip("matplotlib.image")

#: A figure of this report is at least 600×300 px at its DPI (the smallest is 10×3.6 in).
MIN_PIXELS = (300, 600)
#: A blank or single-colour image has a pixel standard deviation of 0; drawn axes, lines and
#: text give well above 0.05 on the 0–1 scale.
MIN_PIXEL_STD = 0.05


@pytest.fixture(scope="module")
def analysis(short_hang: Path) -> Analysis:
    return analyze(short_hang, AnalysisOptions(limbs=("LF", "RH")))


@pytest.fixture(scope="module")
def report(analysis: Analysis, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_report(analysis, tmp_path_factory.mktemp("out") / "report")


def _links(page: Path) -> list[str]:
    return re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page.read_text())


def test_every_link_resolves_and_every_figure_is_linked(report: Path) -> None:
    links = _links(report)
    assert links
    for link in links:
        assert (report.parent / link).is_file(), link
    pngs = {p.name for p in report.parent.glob("*.png")}
    assert pngs == set(links)


def test_figures_are_non_trivial_images(analysis: Analysis, report: Path) -> None:
    expected = {f"torque_fit_{n}.png" for n in analysis.limbs} | {
        f"parameters_{n}.png" for n in analysis.limbs} | {"holdout_rms.png", "conditioning.png"}
    assert expected <= {p.name for p in report.parent.glob("*.png")}
    for png in report.parent.glob("*.png"):
        pixels = np.asarray(matplotlib_image.imread(png), dtype=np.float64)
        assert pixels.shape[0] >= MIN_PIXELS[0] and pixels.shape[1] >= MIN_PIXELS[1], png.name
        assert pixels[..., :3].std() > MIN_PIXEL_STD, png.name


def test_page_carries_the_summary(analysis: Analysis, report: Path) -> None:
    text = report.read_text()
    for name, limb in analysis.limbs.items():
        for method in limb.methods:
            assert f"| {name} | {method} |" in text
        assert f"Base parameters of {name}" in text


def test_existing_folders(analysis: Analysis, report: Path, tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="exists"):
        write_report(analysis, report.parent)
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    with pytest.raises(UsageError, match="not an earlier output"):
        write_report(analysis, other, force=True)
    assert (other / "notes.txt").read_text() == "keep"
    small = dataclasses.replace(analysis, limbs=dict(list(analysis.limbs.items())[:1]))
    page = write_report(small, report.parent, force=True)
    assert page == report
    assert not list(report.parent.glob("torque_fit_RH.png"))  # the old report was replaced
    assert [p.name for p in report.parent.parent.iterdir()] == [report.parent.name]


def test_missing_matplotlib_is_a_usage_error(
    analysis: Analysis, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    with pytest.raises(UsageError, match="legid\\[report\\]"):
        write_report(analysis, tmp_path / "r")
    assert not (tmp_path / "r").exists()
