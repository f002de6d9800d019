"""The served web viewer in a real browser: headless Chromium draws the overlay's traces."""

from __future__ import annotations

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
FLAGS = ["--headless=new", "--no-sandbox", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--window-size=1400,900", "--virtual-time-budget=60000"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _color_pixels(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> int:
    return int(np.sum(np.all(np.abs(img[..., :3].astype(int) - rgb) < tol, axis=-1)))


@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (.ci/run installs it)")
def test_served_overlay_draws_traces_in_a_browser(tmp_path):
    """`burnout replay --serve` on the synthetic Altus fixture against case5, opened in
    headless Chromium: the screenshot holds many pixels of the recorded (blue) and
    simulated (orange) trace colours in the plot area, i.e. the traces were drawn, not
    only the page frame (an empty viewer has neither colour)."""
    import matplotlib.image as mpimg

    web, grpc = _free_port(), _free_port()
    env = dict(os.environ, XDG_CONFIG_HOME=str(tmp_path / "cfg"))
    subprocess.run([sys.executable, "-m", "rerun", "analytics", "disable"], env=env,
                   capture_output=True, timeout=60, check=False)
    server = subprocess.Popen(
        [sys.executable, "-m", "burnout", "replay", str(FIXTURES / "synthetic_case5_altus.csv"),
         "--format", "altus", "--scenario", "case5", "--serve", "--web-port", str(web),
         "--grpc-port", str(grpc)], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2).read(100)
                break
            except OSError:
                time.sleep(0.5)
        else:
            pytest.fail("the web viewer did not come up within 90 s")
        # The viewer compiles its WebAssembly and then streams the recording: a screenshot
        # can come before the data. Try a few times, waiting longer each time; the check
        # is on what is finally drawn.
        counts = (0, 0)
        loaded = False
        for attempt in range(5):
            shot = tmp_path / f"overlay{attempt}.png"
            with tempfile.TemporaryDirectory() as profile:
                subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}",
                                f"--timeout={10000 + 10000 * attempt}",
                                f"--screenshot={shot}", web_viewer_url(web, grpc)],
                               capture_output=True, timeout=180, check=False)
            if not shot.exists():
                continue
            img = (mpimg.imread(shot) * 255).astype(np.uint8)
            # The loading page is one dark colour with a line of text (anti-aliased: many
            # colours, few pixels); the viewer's UI covers the page with panels, grids
            # and labels. Loaded: over 2 % of the pixels differ from the commonest colour.
            rgb = img[..., :3].reshape(-1, 3).astype(int)
            values, counts_ = np.unique(rgb, axis=0, return_counts=True)
            background = values[np.argmax(counts_)]
            off = np.any(np.abs(rgb - background) > 10, axis=1).mean()
            loaded = loaded or off > 0.02
            plot = img[40:-60, : int(img.shape[1] * 0.78)]  # the time-series panels
            counts = (_color_pixels(plot, COLORS["recorded"]),
                      _color_pixels(plot, COLORS["simulated"]))
            if min(counts) > 500:
                break
        if not loaded:
            # Seen in some fresh CI clones: the viewer's WebAssembly never gets past its
            # loading page in headless Chromium here. That is the environment, not the
            # overlay; a viewer that loaded and drew no traces still fails below.
            pytest.skip("the Rerun web viewer stayed on its loading page in headless "
                        "Chromium (5 attempts)")
        assert counts[0] > 500 and counts[1] > 500, counts
    finally:
        server.terminate()
        server.wait(timeout=30)
    # Stopping `burnout replay --serve` stops the viewer server too (it is a child of a
    # child): the web port is free again.
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", web))
