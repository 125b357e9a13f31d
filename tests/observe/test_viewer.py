"""The default recording as a user sees it: rendered by rerun's web viewer in headless Chromium.

The 3D view must frame both totes (their colours fill part of it) and the MPPH and success-rate plots
must have drawn their series. Skipped where Chromium or Playwright is missing.
"""

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from binpick.cell.workcell import TOTE_RGBA
from binpick.config import load_config
from binpick.experiments.runner import run_episode
from binpick.observe.blueprint import MPPH_RGB, SUCCESS_RGB

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_ARGS = [
    "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
]  # fmt: skip
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine")


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int, timeout_s: float) -> None:
    """Wait until the viewer's web server accepts connections."""
    t0 = time.monotonic()
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            assert time.monotonic() - t0 < timeout_s, f"the viewer never listened on {port}"
            time.sleep(0.1)  # polling the port, not waiting out a guess


def _pixels(img: np.ndarray, rgb, tol: int = 40) -> int:
    return int((np.abs(img.astype(int) - np.array(rgb)).max(axis=-1) < tol).sum())


def _looks_right(img: np.ndarray) -> dict:
    """The default layout: the 3D cell on the left three fifths; on the right, camera views on top, the
    two plots in the middle band, the pick log below."""
    h, w = img.shape[:2]
    cell, plots = img[:, : int(0.58 * w)], img[int(0.42 * h) : int(0.64 * h), int(0.62 * w) :]
    rgb = {k: [round(255 * c) for c in v[:3]] for k, v in TOTE_RGBA.items()}
    return {
        "source tote in 3D": _pixels(cell, rgb["source"]) > 500,
        "destination tote in 3D": _pixels(cell, rgb["destination"]) > 300,
        "MPPH series": _pixels(plots, MPPH_RGB) > 40,
        "success-rate series": _pixels(plots, SUCCESS_RGB) > 40,
    }


def test_the_default_recording_shows_the_cell_and_its_plots(tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api")
    import cv2

    # No ladder: the stuck tail's drags after the two picks would only lengthen the recording the viewer loads.
    cfg = load_config(overrides=["scene.objects=4", "scene.object_set=procedural", "seed=1", "recovery.enabled=false"])
    report = run_episode(cfg, tmp_path / "run", record=True)
    assert report["successes"] >= 2, "the plots need two picks to draw a line"
    web, grpc = _port(), _port()
    rerun = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
    cmd = [rerun, "--serve-web", "--web-viewer-port", str(web), "--port", str(grpc), report["recording"]]
    # The `rerun` script starts the native viewer as its child: stop the whole group, or the child lives on.
    server = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    shot = tmp_path / "viewer.png"
    try:
        url = f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy"
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1600, "height": 900})
            _listening(web, 30)
            page.goto(url)
            found, t0 = {}, time.monotonic()
            while time.monotonic() - t0 < 240:  # the wasm viewer loads and renders in software: tens of seconds
                page.screenshot(path=str(shot), timeout=120_000)  # one frame of the software-rendered wasm viewer
                found = _looks_right(cv2.imread(str(shot))[..., ::-1])
                if all(found.values()):
                    break
            browser.close()
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)
    assert all(found.values()), f"{found}; screenshot at {shot}"
