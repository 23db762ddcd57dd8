"""The recording ``robopaint-studio log`` writes, opened as a user does: our own ``rerun`` CLI serving its web
viewer (``rerun --serve-web REC.rrd``, bundled, no network), in headless Chromium (tests/browser.py). Every
camera pane must show the video's pictures and the viewer must report no decode error.

The viewer draws with egui on a WebGL canvas (SwiftShader here), so its text is not in the DOM: a decode error
is found in what the viewer logs to the console (``Error during decoding of <entity>``) and as its pink error
box, and a pane's pixels are found by template matching the camera's decoded source frame in a screenshot.
"""

from __future__ import annotations

import contextlib
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import rerun_cli

from robopaint_studio.episode import open_episode
from tests.browser import (
    browser_page,
    click_button,
    free_port,
    poll_until,
    require_browser,
    screenshot,
    wait_for_viser_scene,
)

#: The viewer binary itself: the venv's ``rerun`` script is a Python wrapper whose child outlives a terminate.
RERUN = Path(rerun_cli.__file__).parent / "rerun"
#: The viewer's error box behind "Failed to decode video ..." (sampled from a screenshot of one).
ERROR_BOX_RGB = (240, 210, 214)
#: Small: SwiftShader draws the whole viewer in software, and each screenshot waits for a new frame (5-20 s
#: here at 1280x800 on a busy 2-core machine).
VIEWPORT = (1024, 640)
#: Correlation of a pane with its camera's picture: 0.94-1.0 once drawn (the side panels closed), 0.61-0.74 (the
#: best place anywhere else) before, in the run that set it.
MATCH = 0.85
#: The viewer's top-bar buttons that toggle its blueprint and selection panels (x from the right edge, rerun 0.46)
PANEL_TOGGLES_X = (-111, -55)
#: How long the viewer may take to load the recording and decode every pane's first pictures.
LOAD_TIMEOUT_S = 150.0


@contextlib.contextmanager
def _served(rrd: Path, log: Path) -> Iterator[str]:
    """``rerun --serve-web`` on free local ports; yields the viewer's URL (connected to the recording)."""
    web, grpc = free_port(), free_port()
    cmd = [str(RERUN), "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web), "--port", str(grpc),
           "--renderer", "webgl", str(rrd)]  # fmt: skip
    with log.open("w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
    try:
        deadline = time.monotonic() + 20
        while True:
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", web), timeout=0.5):
                break
            if proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"rerun --serve-web did not start: {log.read_text()[-2000:]}")
            time.sleep(0.1)
        yield f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy&renderer=webgl"
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def _best_match(shot: np.ndarray, picture: np.ndarray) -> tuple[float, tuple[int, int, int, int]]:
    """(normalised correlation, x, y, w, h) of the best place ``picture`` appears in ``shot``, over scales."""
    gray = cv2.cvtColor(shot, cv2.COLOR_RGB2GRAY)
    pic = cv2.cvtColor(picture, cv2.COLOR_RGB2GRAY)
    best = (-1.0, (0, 0, 0, 0))
    for scale in np.linspace(0.15, 1.0, 35):
        w, h = round(pic.shape[1] * scale), round(pic.shape[0] * scale)
        if w < 24 or h < 16 or w > gray.shape[1] or h > gray.shape[0]:
            continue
        res = cv2.matchTemplate(gray, cv2.resize(pic, (w, h), interpolation=cv2.INTER_AREA), cv2.TM_CCOEFF_NORMED)
        _, score, _, (x, y) = cv2.minMaxLoc(res)
        if score > best[0]:
            best = (float(score), (x, y, w, h))
    return best


def _last_pictures(episode: Path) -> dict[str, np.ndarray]:
    """Each main camera's last picture (where the viewer's time cursor ends)."""
    last = {}
    with open_episode(episode) as ep:
        for cam in ep.cameras:
            if cam.has_video and (cam.kind == "rgb" or cam.stream == "color"):
                last[cam.name] = cam.video().frame(int(cam.alignment().frame[-1]))
    return last


def _assert_every_pane_plays(rrd: Path, pictures: dict[str, np.ndarray], tmp_path: Path) -> None:
    """``rrd`` served by ``rerun --serve-web`` and opened in Chromium: no decode error logged, no error box, and
    every camera pane shows its camera's picture."""
    shots = tmp_path / "shots"
    with _served(rrd, tmp_path / "rerun.log") as url, browser_page(url, screenshot_dir=shots,
                                                                     viewport=VIEWPORT) as page:  # fmt: skip
        console: list[str] = []
        page.on("console", lambda m: console.append(m.text))
        t0 = time.monotonic()
        scores: dict[str, float] = {}
        k = 0
        panels_closed = False
        while True:
            time.sleep(2)
            shot = screenshot(page, shots / f"viewer_{k}.png")  # a screenshot waits for the next frame drawn
            k += 1
            errors = [t for t in console if "Error during decoding" in t or "Failed to decode" in t]
            assert not errors, errors[:3]
            scores = {name: _best_match(shot, pic)[0] for name, pic in pictures.items()}
            shown = ", ".join(f"{n} {v:.2f}" for n, v in scores.items())
            print(f"[web viewer] {time.monotonic() - t0:.1f} s: {shown}")
            if not panels_closed and max(scores.values()) > MATCH:
                # the viewer is up: its blueprint and selection panels closed, the camera panes get the width (at
                # 1024 px they are ~100 px thumbnails, the pictures cropped to the pane's shape)
                for x in PANEL_TOGGLES_X:
                    page.mouse.click(VIEWPORT[0] + x, 18)
                panels_closed = True
                continue
            if (panels_closed and min(scores.values()) > MATCH) or time.monotonic() - t0 > LOAD_TIMEOUT_S:
                break
    error_box = np.all(shot == np.asarray(ERROR_BOX_RGB, np.uint8), axis=-1).sum()
    assert error_box < 200, f"{error_box} pixels of the viewer's error box"
    assert panels_closed and min(scores.values()) > MATCH, f"camera panes not showing their video: {scores}"
    print(f"[web viewer] all {len(scores)} camera panes matched after {k} screenshots: {scores}")


def test_every_camera_pane_plays_in_the_web_viewer(short_sample, tmp_path):
    """Before the fix every HEVC pane showed "Failed to decode video" (here: no HEVC decoder in Chromium at all,
    OperationError: Unsupported configuration); re-encoded by default, all panes play. The recording is the
    ``log`` command's with its default ``--video`` (no overlays: they would cover the pictures compared), run as
    a user runs it, in its own process (in this one, playwright's driver once hung at launch after a recording
    was written here)."""
    require_browser()
    rrd = tmp_path / "sample.rrd"
    cmd = [sys.executable, "-m", "robopaint_studio.cli", "log", str(short_sample), "-o", str(rrd), "--no-overlays"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    _assert_every_pane_plays(rrd, _last_pictures(short_sample), tmp_path)


def test_the_workstations_rerun_button_writes_a_recording_that_plays(short_sample, tmp_path):
    """The GUI's "Write Rerun recording (.rrd)" clicked in the page (the workstation serving the short sample,
    as ``serve`` does), then what it wrote opened in the web viewer: the button's default video plays too."""
    require_browser()
    from robopaint_studio.app.server import start_studio

    folder = tmp_path / "episodes"
    folder.mkdir()
    episode = folder / short_sample.name
    shutil.copy(short_sample, episode)
    running = start_studio(episode, port=free_port(), user="tester")
    try:
        ws = running.workstation
        with browser_page(running.url, screenshot_dir=tmp_path / "gui") as page:
            wait_for_viser_scene(page, timeout_s=120, nodes=["/episode"])
            page.get_by_role("tab", name="Episodes", exact=True).click()
            click_button(page, "Write Rerun recording (.rrd)")
            rrd = poll_until(lambda: ws.last_rerun, timeout_s=180, what="the recording the button writes")
            page.get_by_text("Rerun recording written").first.wait_for(timeout=30_000)
    finally:
        running.stop()
    assert rrd.is_file() and rrd.is_relative_to(folder / ".robopaint")
    _assert_every_pane_plays(rrd, _last_pictures(episode), tmp_path)
