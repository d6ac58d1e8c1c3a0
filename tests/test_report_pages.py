"""The report as a user meets it (issue 19 item 11): the HTML page is self-contained and renders
in a real headless browser; with `--params` on a walking log there is no empty table, no blank
figure and no identification claimed; held-out figures in percent, units, the best estimate
marked."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from legid import AnalysisOptions, analyze
from legid.analysis import Analysis
from legid.command import OutputRequest, analyze_log
from legid.json_output import to_document
from legid.report import HTML_NAME, write_report

matplotlib_image = pytest.importorskip("matplotlib.image")
pytest.importorskip("markdown_it")

#: Colour of `direct` in every figure (legid.predictions.SERIES_COLORS), 0-255.
DIRECT_RGB = (0x1F, 0x77, 0xB4)


@pytest.fixture(scope="module")
def analysis(short_hang: Path) -> Analysis:
    return analyze(short_hang, AnalysisOptions(limbs=("LF",), methods=("direct", "eb")))


@pytest.fixture(scope="module")
def report(analysis: Analysis, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_report(analysis, tmp_path_factory.mktemp("out") / "report")


def _links(page: Path) -> list[str]:
    return re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page.read_text())


def test_html_is_self_contained(report: Path) -> None:
    page = (report.parent / HTML_NAME).read_text()
    sources = re.findall(r'src="([^"]*)"', page)
    assert len(sources) == len(_links(report)) > 0
    assert all(s.startswith("data:image/png;base64,") for s in sources)
    assert "<script" not in page and "http" not in page.split("<body>")[1]
    assert page.count("<table>") >= 3  # run facts, results, base parameters


def test_markdown_has_units_percent_and_the_best_marked(analysis: Analysis,
                                                         report: Path) -> None:
    text = report.read_text()
    assert "held-out / torque RMS [%]" in text
    assert "| unit |" in text and "| N·m·s/rad |" in text and "| kg·m² |" in text
    limb = analysis.limbs["LF"]
    assert limb.true_values is not None
    bold = re.findall(r"\*\*([^*]+)\*\*", text.split("Base parameters of LF")[1])
    assert len(bold) == len(limb.base.names)  # one marked estimate per base parameter


def test_residual_axes_come_from_the_used_samples(analysis: Analysis) -> None:
    from matplotlib.figure import Figure

    from legid.predictions import predict_torques
    from legid.report import figures

    limb = analysis.limbs["LF"]
    inputs = analysis.whole("test")
    used = figures.used_samples(analysis, inputs, limb)
    assert 0 < used.sum() < used.size  # some samples (the reversals) are left out
    pred = predict_torques(analysis)["LF"]
    fig = figures.torque_figure(Figure, pred, used, "direct")
    axes = np.asarray(fig.axes).reshape(len(pred.joints), -1)
    for k in range(len(pred.joints)):
        residual = pred.residual("direct")[:, k]
        used_k = used[:, k]  # joint k's own rows
        lo, hi = axes[k, 1].get_ylim()
        inside = (residual[used_k] >= lo) & (residual[used_k] <= hi)
        assert inside.mean() >= 0.99
        # the axis is not stretched to the reversal spikes when they are larger
        if np.abs(residual[~used_k]).max() > 2 * np.abs(residual[used_k]).max():
            assert hi - lo < np.ptp(residual)
    assert not any(ax.get_legend() for ax in fig.axes)  # the legend is the figure's, outside


def _browser() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    return None


def test_html_renders_in_a_headless_browser(report: Path, tmp_path: Path) -> None:
    browser = _browser()
    if browser is None:
        pytest.skip("no chromium installed (Debian: apt-get install chromium)")
    page = (report.parent / HTML_NAME).resolve().as_uri()
    base = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
            f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([*base, "--dump-dom", page], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert dom.count("<figure>") == len(_links(report)) and "<table>" in dom
    shot = tmp_path / "shot.png"
    subprocess.run([*base, f"--screenshot={shot}", "--window-size=1400,9000", page],
                   capture_output=True, timeout=120, check=True)
    pixels = np.asarray(matplotlib_image.imread(shot), dtype=np.float64)[..., :3] * 255
    assert pixels.std() > 10  # not a blank page
    # the figures were decoded and drawn: pixels of direct's colour, which only the plots use
    near = np.all(np.abs(pixels - np.asarray(DIRECT_RGB)) < 24, axis=-1)
    assert near.sum() > 2000


def test_params_on_a_walking_log_has_no_empty_part(short_hang: Path, ideal_trot: Path,
                                                   tmp_path: Path) -> None:
    hang = analyze(short_hang, AnalysisOptions(methods=("eb",)))
    params = tmp_path / "hang.json"
    params.write_text(json.dumps(to_document(hang)))
    out = tmp_path / "report"
    result = analyze_log(ideal_trot, AnalysisOptions(methods=()),
                         OutputRequest(params=str(params), report=str(out), rrd=None))
    assert result.contact_forces
    text = (out / "report.md").read_text()
    assert "identification," not in text and "no identification" in text
    assert "Results per limb" not in text  # no empty results table
    for line in text.splitlines():  # no table row without a value
        if line.startswith("|") and not line.startswith("|---"):
            assert any(c.strip() for c in line.strip("|").split("|")[1:]), line
    pngs = {p.name for p in out.glob("*.png")}
    assert pngs == {"contacts.png", "contact_forces.png"}  # no blank held-out or condition plot
    for png in out.glob("*.png"):
        pixels = np.asarray(matplotlib_image.imread(png), dtype=np.float64)
        assert pixels[..., :3].std() > 0.05, png.name
