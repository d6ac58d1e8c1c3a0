"""The real Rerun web viewer in headless Chromium, driven over the DevTools protocol (tests and
manual inspection: ``python tests/rerun_viewer.py FILE.rrd OUT_DIR``).

``rerun --serve-web`` of the installed rerun-sdk serves the file; Chromium renders it with
software WebGL (SwiftShader). :class:`Viewer` takes screenshots, sends keys and clicks, and
keeps the page's console messages.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Any

WIDTH, HEIGHT = 1600, 1000


def chromium() -> str | None:
    """The Chromium executable, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def rerun_cli() -> str | None:
    """The installed rerun-sdk's ``rerun`` executable, or None."""
    return shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Viewer:
    """A served ``.rrd`` open in headless Chromium (a context manager)."""

    def __init__(self, rrd: Path) -> None:
        import websocket  # websocket-client

        rerun, browser = rerun_cli(), chromium()
        if rerun is None or browser is None:
            raise RuntimeError("needs the rerun CLI and Chromium")
        self._folder = tempfile.mkdtemp(prefix="legid-viewer-")
        web, grpc, devtools = _free_port(), _free_port(), _free_port()
        env = {**os.environ, "RERUN_ANALYTICS": "0"}
        self._server = subprocess.Popen(
            [rerun, "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web),
             "--port", str(grpc), str(rrd)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        url = (f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy")
        self._browser = subprocess.Popen(
            [browser, "--headless=new", "--no-sandbox", "--use-gl=angle",
             "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
             f"--remote-debugging-port={devtools}", f"--user-data-dir={self._folder}",
             f"--window-size={WIDTH},{HEIGHT}", "--hide-scrollbars", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.console: list[str] = []
        self._id = 0
        page = self._page(devtools)
        self._ws = websocket.create_connection(page, timeout=60, suppress_origin=True)
        self.call("Runtime.enable")
        self.call("Log.enable")
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False})
        self._wait_for_server(web)
        self.call("Page.navigate", {"url": url})

    @staticmethod
    def _page(port: int) -> str:
        deadline = time.monotonic() + 60
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=5) as r:
                    pages = [p for p in json.load(r) if p.get("type") == "page"]
                if pages:
                    return str(pages[0]["webSocketDebuggerUrl"])
            except OSError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError("Chromium did not start")
            time.sleep(0.2)

    @staticmethod
    def _wait_for_server(port: int) -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            with contextlib.suppress(OSError), urllib.request.urlopen(
                    f"http://127.0.0.1:{port}/", timeout=5):
                return
            time.sleep(0.2)
        raise RuntimeError("rerun --serve-web did not start")

    def call(self, method: str, params: dict[str, Any] | None = None) -> dict[str, Any]:
        """One DevTools command; events that arrive meanwhile are kept (console messages)."""
        self._id += 1
        self._ws.send(json.dumps({"id": self._id, "method": method, "params": params or {}}))
        while True:
            message = json.loads(self._ws.recv())
            if message.get("id") == self._id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return dict(message.get("result", {}))
            self._keep(message)

    def _keep(self, message: dict[str, Any]) -> None:
        if message.get("method") == "Runtime.consoleAPICalled":
            args = message["params"].get("args", [])
            self.console.append(" ".join(str(a.get("value", a.get("description", "")))
                                         for a in args))
        elif message.get("method") == "Log.entryAdded":
            self.console.append(str(message["params"]["entry"].get("text", "")))

    def screenshot(self, path: Path | None = None) -> bytes:
        """A PNG of the page (written to ``path`` too when given)."""
        data = base64.b64decode(self.call("Page.captureScreenshot", {"format": "png"})["data"])
        if path is not None:
            path.write_bytes(data)
        return data

    def key(self, key: str, code: str, key_code: int, modifiers: int = 0) -> None:
        """Press and release one key (DevTools ``Input.dispatchKeyEvent``)."""
        for kind in ("keyDown", "keyUp"):
            self.call("Input.dispatchKeyEvent", {
                "type": kind, "key": key, "code": code, "windowsVirtualKeyCode": key_code,
                "nativeVirtualKeyCode": key_code, "modifiers": modifiers})

    def click(self, x: float, y: float) -> None:
        for kind in ("mouseMoved", "mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y,
                                                   "button": "left", "clickCount": 1})

    def wait(self, seconds: float) -> None:
        """Let the page run (and collect its console) for ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.call("Runtime.evaluate", {"expression": "1"})
            time.sleep(0.5)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._ws.close()
        for process in (self._browser, self._server):
            process.terminate()
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        shutil.rmtree(self._folder, ignore_errors=True)

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()


@contextlib.contextmanager
def viewer(rrd: Path) -> Iterator[Viewer]:
    """:class:`Viewer` as a context manager function."""
    with Viewer(rrd) as v:
        yield v


if __name__ == "__main__":
    rrd, out = Path(sys.argv[1]), Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    with Viewer(rrd) as v:
        for k in range(int(sys.argv[3]) if len(sys.argv) > 3 else 6):
            v.wait(10)
            v.screenshot(out / f"shot{k}.png")
        print("\n".join(v.console))
