"""The served web viewer in a real browser: headless Chromium draws the overlay's traces."""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from replay.overlay import COLORS, web_viewer_url

FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# The flags from shared/notes/ecosystem.md: software GL (SwiftShader), no network chatter.
# No --virtual-time-budget: virtual time runs ahead while the viewer compiles its
# WebAssembly (nothing is "pending" then), so a screenshot taken when the budget ends
# can catch the loading page however large the budget. The test drives the browser over
# the DevTools protocol instead and takes screenshots in real time until the traces show.
FLAGS = ["--headless=new", "--no-sandbox", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--window-size=1400,900"]
LOAD_TIMEOUT_S = 150.0
SHOT_INTERVAL_S = 1.0  # how often the page is looked at while the viewer loads


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _loaded(img: np.ndarray) -> bool:
    """The loading page is one dark colour with a line of text (anti-aliased: many
    colours, few pixels); the viewer's UI covers the page with panels, grids and labels.
    Loaded: over 2 % of the pixels differ from the commonest colour."""
    rgb = img[..., :3].reshape(-1, 3).astype(int)
    # The commonest colour, each colour as one integer (0xRRGGBB sorts as the rows do, so
    # a tie picks the same colour as np.unique over rows did, at a fraction of its time).
    codes = (rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]
    values, counts = np.unique(codes, return_counts=True)
    code = int(values[np.argmax(counts)])
    background = np.array([code >> 16, (code >> 8) & 0xFF, code & 0xFF])
    return bool(np.any(np.abs(rgb - background) > 10, axis=1).mean() > 0.02)


class Browser:
    """One headless Chromium for the module's tests, driven over the DevTools protocol
    (tornado's websocket): its start is paid once; each test opens its page in a tab
    of its own (`screenshots`), closed when the test is done."""

    def __init__(self, tmp_path: Path) -> None:
        import asyncio

        self.port = _free_port()
        profile = tempfile.mkdtemp(dir=tmp_path)
        self.proc = subprocess.Popen([CHROMIUM, *FLAGS, f"--user-data-dir={profile}",
                                      f"--remote-debugging-port={self.port}", "about:blank"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # tornado finds its loop through asyncio's current loop, which an earlier
        # asyncio.run() (the live-viewer tests) leaves unset: set ours for the module.
        self.loop = asyncio.new_event_loop()
        asyncio.set_event_loop(self.loop)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                self._json("version")
                return
            except OSError:
                time.sleep(0.3)
        self.close()
        raise AssertionError("headless Chromium did not open its DevTools port")

    def _json(self, path: str, method: str = "GET"):
        import json

        req = urllib.request.Request(f"http://127.0.0.1:{self.port}/json/{path}",
                                     method=method)
        with urllib.request.urlopen(req, timeout=10) as r:
            body = r.read()
        try:
            return json.loads(body)
        except ValueError:  # /json/close answers in plain text
            return body

    def screenshots(self, url: str, tmp_path: Path):
        """Open `url` in a new tab and yield a screenshot (RGBA uint8) every
        SHOT_INTERVAL_S of real time, for up to LOAD_TIMEOUT_S."""
        import asyncio
        import base64
        import io
        import json

        import matplotlib.image as mpimg
        from tornado.websocket import websocket_connect

        tab = self._json("new?about:blank", method="PUT")  # PUT: Chromium >= 111
        loop = self.loop

        async def connect():
            return await websocket_connect(tab["webSocketDebuggerUrl"],
                                           max_message_size=1 << 28)

        ws = loop.run_until_complete(connect())

        async def read():
            return await asyncio.wait_for(ws.read_message(), 60)

        ids = iter(range(1, 1 << 30))

        def call(method: str, **params) -> dict:
            i = next(ids)
            ws.write_message(json.dumps({"id": i, "method": method, "params": params}))
            while True:
                raw = loop.run_until_complete(read())
                assert raw is not None, "DevTools connection closed"
                msg = json.loads(raw)
                if msg.get("id") == i:
                    return msg.get("result", {})

        try:
            call("Page.enable")
            call("Page.navigate", url=url)
            end = time.monotonic() + LOAD_TIMEOUT_S
            while time.monotonic() < end:
                time.sleep(SHOT_INTERVAL_S)
                png = base64.b64decode(call("Page.captureScreenshot", format="png")["data"])
                (tmp_path / "overlay.png").write_bytes(png)
                yield (mpimg.imread(io.BytesIO(png), format="png") * 255).astype(np.uint8)
        finally:
            ws.close()
            with contextlib.suppress(OSError):  # a browser gone already fails the test
                self._json(f"close/{tab['id']}")

    def close(self) -> None:
        import asyncio

        self.proc.terminate()
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        asyncio.set_event_loop(None)
        self.loop.close()


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    b = Browser(tmp_path_factory.mktemp("chromium"))
    yield b
    b.close()


@pytest.fixture(scope="module")
def rerun_config(tmp_path_factory) -> Path:
    """An XDG config folder with Rerun's analytics off (`rerun analytics disable`, run
    once for the module's servers)."""
    cfg = tmp_path_factory.mktemp("cfg")
    env = dict(os.environ, XDG_CONFIG_HOME=str(cfg))
    subprocess.run([sys.executable, "-m", "rerun", "analytics", "disable"], env=env,
                   capture_output=True, timeout=60, check=False)
    return cfg


def _color_pixels(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> int:
    return int(np.sum(np.all(np.abs(img[..., :3].astype(int) - rgb) < tol, axis=-1)))


ONE = ([str(FIXTURES / "synthetic_case5_altus.csv"), "--format", "altus"],
       ("recorded", "simulated"))
# Two recordings and a --vary band: the second flight's palette colour and the band's
# colour must be drawn too.
SEVERAL = ([str(FIXTURES / "synthetic_case5_altus.csv"), str(FIXTURES / "synthetic_case5.tlog"),
            "--align", "event", "--vary", "roll_rate_scale=normal(1,0.05)", "--runs", "3"],
           ("recorded", "simulated", "second", "band"))


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (.ci/run installs it)")
@pytest.mark.parametrize("files, colours", [ONE, SEVERAL], ids=["one", "several+band"])
def test_served_overlay_draws_traces_in_a_browser(tmp_path, browser, rerun_config, files,
                                                  colours):
    """`burnout replay --serve` on the synthetic fixtures against case5, opened in
    headless Chromium: the screenshot holds many pixels of each expected trace colour
    (recorded blue, simulated orange; with two recordings and a band, the second
    recording's green and the band's light orange) in the plot area, i.e. the traces
    were drawn, not only the page frame (an empty viewer has none of them)."""
    from replay.overlay import _PALETTE

    palette = {**COLORS, "second": _PALETTE[0]}
    web, grpc = _free_port(), _free_port()
    env = dict(os.environ, XDG_CONFIG_HOME=str(rerun_config))
    server = subprocess.Popen(
        [sys.executable, "-m", "burnout", "replay", *files,
         "--scenario", "case5", "--serve", "--web-port", str(web),
         "--grpc-port", str(grpc)], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 150  # the band runs its simulations first
        while time.monotonic() < deadline:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2).read(100)
                break
            except OSError:
                time.sleep(0.5)
        else:
            pytest.fail("the web viewer did not come up within 150 s")
        # The viewer compiles its WebAssembly and then streams the recording: screenshot
        # every SHOT_INTERVAL_S until the traces are drawn (or the time is up); the check
        # is on the last screenshot.
        shots = browser.screenshots(web_viewer_url(web, grpc), tmp_path)
        counts, img = tuple(0 for _ in colours), None
        try:
            for img in shots:
                plot = img[40:-60, : int(img.shape[1] * 0.6)]  # the time-series panels
                counts = tuple(_color_pixels(plot, palette[c]) for c in colours)
                if min(counts) > 500:
                    break
        finally:
            shots.close()  # closes the tab
        assert img is not None and _loaded(img), (
            f"the viewer never left its loading page in {LOAD_TIMEOUT_S:g} s")
        assert min(counts) > 500, dict(zip(colours, counts, strict=True))
    finally:
        server.terminate()
        server.wait(timeout=30)
    # Stopping `burnout replay --serve` stops the viewer server too (it is a child of a
    # child): the web port is free again. SO_REUSEADDR lets the probe past the server's
    # side of the browser's connections left in TIME_WAIT (the shared browser keeps its
    # connections until the module ends), never past a socket still listening there.
    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        probe.bind(("127.0.0.1", web))
        probe.listen()
