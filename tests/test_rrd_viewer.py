"""The robot moves in the real Rerun web viewer (``rerun --serve-web`` of the installed rerun-sdk,
headless Chromium with software WebGL): two times of the recording show different pixels, and
the viewer does not discard our joint transforms. Skipped without Chromium."""

from __future__ import annotations

import io
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb

from legid.diagnostics.blueprint import robot_view
from legid.diagnostics.robot import log_robot
from legid.io import read_recording

rerun_viewer = pytest.importorskip("rerun_viewer")
pytest.importorskip("websocket")
Image = pytest.importorskip("PIL.Image")

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(rerun_viewer.chromium() is None or rerun_viewer.rerun_cli() is None,
                       reason="needs Chromium and the rerun CLI"),
]

#: The time field of the time panel, in page pixels at the viewer's 1600×1000 window.
TIME_FIELD = (366, 864)
#: The 3D view's area (left, top, right, bottom) with the side panels hidden.
VIEW_BOX = (20, 60, 1580, 840)
#: Software rendering takes 30–45 s to show the data on an idle machine.
LOAD_TIMEOUT_S = 420
#: Share of the 3D view's pixels that, off its background, say the data is drawn.
DRAWN_SHARE = 0.005


def _pixels(png: bytes) -> np.ndarray:
    image = Image.open(io.BytesIO(png)).convert("RGB").crop(VIEW_BOX)
    return np.asarray(image, dtype=np.int16)


def _small_rrd(log: Path, out: Path) -> None:
    """The robot of a log, animated as the .rrd animates it, in a 3D view alone."""
    rec = rr.RecordingStream("legid-viewer-test", send_properties=False)
    rec.save(out)
    view, warnings = log_robot(rec, read_recording(log), None)
    assert view is not None, warnings
    rec.send_blueprint(rrb.Blueprint(
        robot_view(view), rrb.BlueprintPanel(state="hidden"),
        rrb.SelectionPanel(state="hidden"), rrb.TimePanel(timeline="time", state="expanded",
                                                          play_state="paused")))
    rec.flush()
    rec.disconnect()


def _go_to(viewer: object, seconds: float) -> None:
    v = viewer
    v.click(*TIME_FIELD)  # type: ignore[attr-defined]
    v.key("a", "KeyA", 65, modifiers=2)  # type: ignore[attr-defined]  # Ctrl+A
    v.call("Input.insertText", {"text": f"{seconds}s"})  # type: ignore[attr-defined]
    v.key("Enter", "Enter", 13)  # type: ignore[attr-defined]
    v.wait(8)  # type: ignore[attr-defined]


def _drawn(pixels: np.ndarray) -> bool:
    """The 3D view holds something besides its background and grid: more than
    :data:`DRAWN_SHARE` of its pixels far (> 40 in a channel) from the view's median colour (an
    empty view with its grid: 0 %; the short hang's robot: 1.8 %)."""
    background = np.median(pixels.reshape(-1, 3), axis=0)
    return bool((np.abs(pixels - background).max(axis=-1) > 40).mean() > DRAWN_SHARE)


def _loaded(viewer: object, folder: Path) -> np.ndarray:
    """Wait until the viewer has drawn the data and settled (two screenshots 10 s apart differ
    in < 0.1 % of the pixels, after the page changed from its first look or with the robot
    already drawn in it: an idle machine draws it before the first look); its pixels. Every
    screenshot is kept in ``folder``."""
    deadline = time.monotonic() + LOAD_TIMEOUT_S
    first: np.ndarray | None = None
    last: np.ndarray | None = None
    k = 0
    while time.monotonic() < deadline:
        viewer.wait(10)  # type: ignore[attr-defined]
        now = _pixels(viewer.screenshot(folder / f"loading{k}.png"))  # type: ignore[attr-defined]
        k += 1
        first = now if first is None else first
        settled = last is not None and (np.abs(now - last).max(axis=-1) > 40).mean() < 1e-3
        if settled and ((np.abs(now - first).max(axis=-1) > 40).mean() > 0.01 or _drawn(now)):
            return now
        last = now
    if not any("Starting app" in line for line in viewer.console):  # type: ignore[attr-defined]
        # SwiftShader on a machine at load 20+ may not even compile the viewer in time:
        # that says nothing about the file.
        pytest.skip("the web viewer did not start in time (software rendering, loaded machine)")
    pytest.fail(f"the viewer started but showed no data in time (screenshots in {folder})")


def test_the_robot_moves_in_the_viewer(short_hang: Path, tmp_path: Path) -> None:
    rrd = tmp_path / "robot.rrd"
    _small_rrd(short_hang, rrd)
    with rerun_viewer.Viewer(rrd) as viewer:
        _loaded(viewer, tmp_path)
        _go_to(viewer, 0.4)
        early_png = viewer.screenshot(tmp_path / "t0.4.png")
        _go_to(viewer, 0.9)
        late_png = viewer.screenshot(tmp_path / "t0.9.png")
        _go_to(viewer, 0.4)
        again_png = viewer.screenshot(tmp_path / "t0.4-again.png")
        console = "\n".join(viewer.console)
    early, late, again = _pixels(early_png), _pixels(late_png), _pixels(again_png)
    changed = np.abs(early - late).max(axis=-1) > 40
    assert changed.mean() > 0.002, f"the robot did not move ({changed.mean():.5f} changed)"
    # The same time draws the same picture: the change is the motion, not rendering noise.
    assert (np.abs(early - again).max(axis=-1) > 40).mean() < 0.2 * changed.mean()
    assert "same child frame" not in console, console[-2000:]
