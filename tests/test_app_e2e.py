"""End to end: the workstation on the sample episode, driven through a real headless Chromium (Debian's
chromium, WebGL on SwiftShader): the scene renders, a tuning slider moved in the page re-solves on the server,
and the approve button clicked in the page lands in the review store. Screenshots go to the folder printed
(``screenshots/`` under the test's tmp path)."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from tests.browser import (
    browser_page,
    click_button,
    free_port,
    poll_until,
    require_browser,
    scene_image,
    screenshot_not_blank,
    set_slider,
    wait_for_viser_scene,
)

pytestmark = pytest.mark.slow


def open_tab(page, name: str) -> None:
    page.get_by_role("tab", name=name).click()
    page.wait_for_timeout(200)


def test_workstation_in_a_real_browser(sample: Path, tmp_path: Path) -> None:
    require_browser()
    from robopaint_studio.app.server import start_studio
    from robopaint_studio.review.sidecar import EpisodeSidecar, sidecar_path_for
    from robopaint_studio.review.store import ReviewStore

    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    shots = tmp_path / "screenshots"
    print(f"\nscreenshots: {shots}")
    running = start_studio(folder / sample.name, port=free_port(), user="e2e")
    ws, studio = running.workstation, running.workstation.studio
    try:
        with browser_page(running.url, screenshot_dir=shots, viewport=(1600, 1000)) as page:
            wait_for_viser_scene(page, timeout_s=120, nodes=["/episode"])
            page.wait_for_timeout(500)
            full = screenshot_not_blank(page, shots / "workstation.png")
            scene = scene_image(page, shots / "scene.png")
            assert scene.std() > 3.0 and full.shape[0] >= 900

            # a tuning slider moved in the page: the server re-solves this frame and the episode
            q_before = studio.solution_at(studio.frame)["right"].q.copy()
            hash_before = studio.params.hash()
            open_tab(page, "Tuning")
            set_slider(page, "Tactile weight", 0.0)
            poll_until(lambda: studio.params.tactile_weight == 0.0, timeout_s=20, what="the slider on the server")
            assert studio.params.hash() != hash_before
            poll_until(lambda: ws.flush(1) and ws.last_view is not None
                       and np.abs(ws.last_view.solution["right"].q - q_before).max() > 1e-4,
                       timeout_s=30, what="a changed solution")  # fmt: skip
            poll_until(lambda: studio.job is not None and studio.job.done
                       and studio.job.params_hash == studio.params.hash(), timeout_s=60,
                       what="the background re-solve")  # fmt: skip
            screenshot_not_blank(page, shots / "tuning.png")

            # approve through the page
            open_tab(page, "Review")
            click_button(page, "Approve")
            rel = studio.current.relative

            def approved() -> bool:
                with ReviewStore.open(folder) as store:
                    return store.get(rel).status == "approved"

            poll_until(approved, timeout_s=20, what="the approval in the review store")
            with ReviewStore.open(folder) as store:
                review = store.get(rel)
            assert review.updated_by == "e2e" and review.status_params_hash == studio.params.hash()
            time.sleep(0.3)
            screenshot_not_blank(page, shots / "approved.png")

            # a second tab on the same server shows the same review state
            second = page.context.new_page()
            second.goto(running.url)
            wait_for_viser_scene(second, timeout_s=120, nodes=["/episode"])
            open_tab(second, "Review")
            second.locator("strong").filter(has_text="approved").first.wait_for(timeout=20_000)  # the status line
            screenshot_not_blank(second, shots / "second_tab.png")
            second.close()

            # a virtual camera from the browser's viewport, saved in the sidecar (not in the HDF5 file)
            open_tab(page, "Cameras")
            click_button(page, "New view from the current viewport")
            sidecar = sidecar_path_for(folder / sample.name)
            poll_until(lambda: sidecar.exists() and EpisodeSidecar.load(folder / sample.name).view("view_1"),
                       timeout_s=20, what="the new view in the sidecar")  # fmt: skip
            view = EpisodeSidecar.load(folder / sample.name).view("view_1")
            assert view.width == 640 and view.height > 100 and view.K[0, 0] > 0
            poll_until(lambda: "view_1" in ws.scene.frustums, timeout_s=10, what="the view's frustum")
    finally:
        running.stop()
    assert (shots / "workstation.png").stat().st_size > 10_000
