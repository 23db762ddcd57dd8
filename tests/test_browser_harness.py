"""The headless-Chromium harness (tests/browser.py) against a minimal in-process viser server: a real browser loads
the page, renders the scene with WebGL, and GUI input made in the page reaches the Python callbacks."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.browser import (
    assert_not_blank,
    browser_page,
    chromium_pids,
    click_button,
    free_port,
    gui_value,
    poll_until,
    require_browser,
    scene_image,
    screenshot,
    screenshot_not_blank,
    select_dropdown,
    set_checkbox,
    set_number,
    set_slider,
    wait_for_viser_scene,
)


class Recorder:
    """Values the GUI callbacks saw, written from viser's threads and read by the test."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.events: list[tuple[str, object]] = []

    def add(self, name: str, value: object) -> None:
        with self.lock:
            self.events.append((name, value))

    def values(self, name: str) -> list[object]:
        with self.lock:
            return [v for n, v in self.events if n == name]


@pytest.fixture
def viser_app() -> Iterator[tuple[str, Recorder]]:
    """A viser server with a box, a frame and one GUI element of each kind whose callbacks record into a Recorder."""
    require_browser()  # skip before starting a server nobody will load
    import viser

    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    rec = Recorder()
    try:
        server.scene.add_box("/box", dimensions=(1.0, 1.0, 1.0), color=(220, 40, 40))
        server.scene.add_frame("/frame", axes_length=0.6, axes_radius=0.03, position=(0.0, 0.0, 0.8))
        button = server.gui.add_button("Paint")
        slider = server.gui.add_slider("Speed", min=0.0, max=10.0, step=0.5, initial_value=2.0)
        number = server.gui.add_number("Count", initial_value=3, step=1)
        checkbox = server.gui.add_checkbox("Enabled", initial_value=False)
        dropdown = server.gui.add_dropdown("Mode", options=("fast", "slow", "off"), initial_value="fast")
        button.on_click(lambda _: rec.add("button", True))
        slider.on_update(lambda _: rec.add("slider", slider.value))
        number.on_update(lambda _: rec.add("number", number.value))
        checkbox.on_update(lambda _: rec.add("checkbox", checkbox.value))
        dropdown.on_update(lambda _: rec.add("dropdown", dropdown.value))
        yield f"http://127.0.0.1:{port}", rec
    finally:
        server.stop()


@pytest.mark.slow
def test_gui_drives_server_through_chromium(viser_app: tuple[str, Recorder], tmp_path: Path) -> None:
    """Scene renders (not blank), and button, slider, number, checkbox and dropdown input reach the callbacks."""
    url, rec = viser_app
    shots = tmp_path / "screenshots"
    print(f"\nscreenshots in {shots}")
    t0 = time.monotonic()
    with browser_page(url, screenshot_dir=shots) as page:
        t_launch = time.monotonic() - t0
        t_scene = wait_for_viser_scene(page, timeout_s=90, nodes=["/box", "/frame"])
        print(f"launch {t_launch:.2f} s, first scene {t_scene:.2f} s")

        screenshot_not_blank(page, shots / "scene.png")
        scene = scene_image(page, shots / "canvas.png")
        assert_not_blank(scene)
        red = (scene[..., 0] > 150) & (scene[..., 1] < 100) & (scene[..., 2] < 100)
        assert red.mean() > 0.005, "the red box is not in the rendered canvas"

        click_button(page, "Paint")
        poll_until(lambda: rec.values("button"), what="the button click on the server")

        assert set_slider(page, "Speed", 7.5) == pytest.approx(7.5)
        poll_until(lambda: rec.values("slider") and rec.values("slider")[-1] == pytest.approx(7.5), what="slider 7.5")
        assert set_slider(page, "Speed", 3.5) == pytest.approx(3.5)
        poll_until(lambda: rec.values("slider")[-1] == pytest.approx(3.5), what="slider 3.5")
        assert set_slider(page, "Speed", 0.0) == 0.0  # an end: Home
        poll_until(lambda: rec.values("slider")[-1] == 0.0, what="slider at its minimum")
        assert gui_value(page, "Speed") == 0.0

        set_number(page, "Count", 12)
        poll_until(lambda: rec.values("number") and rec.values("number")[-1] == 12, what="number 12")

        set_checkbox(page, "Enabled", True)
        poll_until(lambda: rec.values("checkbox") == [True], what="checkbox ticked")
        assert gui_value(page, "Enabled") is True

        select_dropdown(page, "Mode", "slow")
        poll_until(lambda: rec.values("dropdown") and rec.values("dropdown")[-1] == "slow", what="dropdown 'slow'")
        screenshot_not_blank(page, shots / "after_input.png")
        print("server saw", rec.events)
    assert (shots / "scene.png").stat().st_size > 0
    assert (shots / "console.txt").read_text().count("Connected!") >= 1


@pytest.mark.slow
def test_blank_page_is_rejected_and_browser_is_cleaned_up(tmp_path: Path) -> None:
    """A real about:blank screenshot fails assert_not_blank (and screenshot_not_blank); no process is left behind."""
    shots, profile = tmp_path / "screenshots", tmp_path / "profile"
    with browser_page("about:blank", screenshot_dir=shots, user_data_dir=profile) as page:
        img = screenshot(page, shots / "blank.png")
        assert chromium_pids(profile), "no chromium process found for this browser while it is open"
        with pytest.raises(AssertionError, match="looks blank"):
            screenshot_not_blank(page, shots / "blank_again.png")
    with pytest.raises(AssertionError, match="looks blank"):
        assert_not_blank(img)
    assert not chromium_pids(profile), "chromium processes outlived browser_page"


@pytest.mark.slow
def test_failure_inside_block_saves_screenshot_and_closes(tmp_path: Path) -> None:
    """An exception in the with-block still closes Chromium and leaves failure.png for the CI log."""
    shots, profile = tmp_path / "screenshots", tmp_path / "profile"
    with (
        pytest.raises(RuntimeError, match="boom"),
        browser_page("about:blank", screenshot_dir=shots, user_data_dir=profile) as page,
    ):
        page.set_content("<h1>hello</h1>")
        raise RuntimeError("boom")
    assert (shots / "failure.png").is_file()
    assert not chromium_pids(profile), "chromium processes outlived browser_page"


def test_assert_not_blank_on_synthetic_images() -> None:
    """Uniform images (white, black, one grey) fail; a picture with structure passes."""
    for fill in (0, 128, 255):
        with pytest.raises(AssertionError, match="looks blank"):
            assert_not_blank(np.full((80, 120, 3), fill, np.uint8))
    noisy = np.full((80, 120, 3), 255, np.uint8)
    noisy[0, 0] = 254  # a single off pixel is still blank
    with pytest.raises(AssertionError, match="looks blank"):
        assert_not_blank(noisy)
    ramp = np.broadcast_to(np.linspace(0, 255, 120, dtype=np.uint8)[None, :, None], (80, 120, 3)).copy()
    assert_not_blank(ramp)
