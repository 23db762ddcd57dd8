"""End to end: the workstation on the sample episode, driven through a real headless Chromium (Debian's
chromium, WebGL on SwiftShader): the scene renders, a tuning slider moved in the page re-solves on the server,
and the approve button clicked in the page lands in the review store. Screenshots go to the folder printed
(``screenshots/`` under the test's tmp path)."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.browser import (
    browser_page,
    click_button,
    free_port,
    gui_control,
    gui_value,
    poll_until,
    require_browser,
    scene_image,
    screenshot_not_blank,
    select_dropdown,
    set_slider,
    wait_for_viser_scene,
)
from tests.studio_process import serve_process

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[1]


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
            click_button(page, "Approve (A)")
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
            view = EpisodeSidecar.load(folder / sample.name).view("view_1").camera
            assert view.width == 640 and view.height > 100 and view.K[0, 0] > 0
            poll_until(lambda: "view_1" in ws.scene.frustums, timeout_s=10, what="the view's frustum")
            # a fresh name is offered, the page's camera stepped back so the frustum does not cover the view,
            # the frustum is labelled, and only a virtual view can be removed
            poll_until(lambda: gui_value(page, "New view name") == "view_2", timeout_s=10, what="a fresh view name")
            client = next(iter(ws.server.get_clients().values()))
            poll_until(lambda: np.linalg.norm(client.camera.position - view.T_world_cam[:3, 3]) > 0.3, timeout_s=10,
                       what="the viewport stepping back")  # fmt: skip
            assert ws.scene.frustum_labels["view_1"].text == "view_1"
            page.locator("button[id]").filter(has_text="Remove this virtual view").wait_for(timeout=10_000)
            select_dropdown(page, "Camera", "RGB_Camera0")
            page.locator("button[id]").filter(has_text="Remove this virtual view").wait_for(state="hidden")
            # an edited camera says so, on its frustum and its view
            moved = studio.camera("RGB_Camera0").T_world_cam.copy()
            moved[:3, 3] += [0.0, 0.0, 0.01]
            ws.set_camera_pose("RGB_Camera0", moved)
            poll_until(lambda: ws.scene.frustum_labels["RGB_Camera0"].text == "RGB_Camera0 (edited)", timeout_s=10,
                       what="the edited label")  # fmt: skip
            # a camera enlarged in a floating panel, readable
            open_tab(page, "Timeline")
            select_dropdown(page, "Enlarge", "RGB_Camera0")
            widest = "() => Math.max(0, ...[...document.querySelectorAll('img')].map((e) => e.clientWidth))"
            page.wait_for_function(f"({widest})() >= 450", timeout=20_000)  # the thumbnails are ~226 px
            screenshot_not_blank(page, shots / "enlarged.png")
    finally:
        running.stop()
    assert (shots / "workstation.png").stat().st_size > 10_000


def _outside_read(store: Path) -> None:
    """A read of the review database by another program, as the bug report did (the sqlite3 shell where
    installed, else Python's sqlite3 in another process)."""
    if shutil.which("sqlite3"):
        out = subprocess.run(["sqlite3", str(store), "SELECT status FROM episodes"], capture_output=True,
                             text=True, check=True, timeout=30)  # fmt: skip
        assert "approved" in out.stdout
    else:
        code = "import sqlite3, sys; c = sqlite3.connect(sys.argv[1]); c.execute('SELECT 1'); c.close()"
        subprocess.run([sys.executable, "-c", code, str(store)], check=True, timeout=30)


def test_decisions_survive_an_export_an_outside_reader_and_a_kill(sample: Path, tmp_path: Path) -> None:
    """The lost-decisions bug, the way it broke: the studio in its own process, a decision in the page, the
    GUI's export (a second open of the store), a read of the database by another program, more decisions in
    the page, then SIGKILL: every decision the page showed as saved is on disk, and the export wrote the
    approved parameters."""
    require_browser()
    import h5py

    from robopaint_studio.review.store import ReviewStore, store_path

    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    shots = tmp_path / "screenshots"
    port = free_port()
    proc = serve_process(folder / sample.name, port)
    try:
        with browser_page(f"http://localhost:{port}", screenshot_dir=shots, viewport=(1600, 1000)) as page:
            wait_for_viser_scene(page, timeout_s=120, nodes=["/episode"])
            open_tab(page, "Review")
            click_button(page, "Approve (A)")
            page.locator("strong").filter(has_text="approved").first.wait_for(timeout=30_000)

            open_tab(page, "Episodes")
            select_dropdown(page, "Format", "df2r")
            click_button(page, "Export")
            page.get_by_text(re.compile(r"1 exported, 0 already there, 0 failed")).wait_for(timeout=300_000)

            _outside_read(store_path(folder))

            open_tab(page, "Review")
            click_button(page, "Needs work (W)")
            page.locator("strong").filter(has_text="needs_work").first.wait_for(timeout=30_000)
            gui_control(page, "Tag").fill("after export")
            click_button(page, "Add tag")
            page.get_by_text("tags: after export").first.wait_for(timeout=30_000)
            screenshot_not_blank(page, shots / "before_kill.png")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(30)
    with ReviewStore.open(folder) as store:
        review = store.get(sample.name)
        history = [c.after for c in store.history(sample.name) if c.action == "status"]
    assert review.status == "needs_work" and review.tags == {"after export"}, review
    assert history == ["approved", "needs_work"]
    df2r = folder / "robopaint_export" / "df2r" / sample.name.replace("_glove.hdf5", "_dh13.hdf5")
    with h5py.File(df2r) as f:
        root = f.get("dataset", f)
        assert root.attrs["retarget_params_hash"] == json.loads(root.attrs["review_record"])["params_hash"]


def test_the_chinese_task_name_renders(sample: Path, tmp_path: Path) -> None:
    """Real task names are Chinese: the Review tab shows the sample's, drawn with real glyphs (distinct shapes,
    not the one "missing glyph" box every character gets without a CJK font)."""
    require_browser()
    from robopaint_studio.app.server import start_studio
    from robopaint_studio.episode import open_episode

    with open_episode(sample) as ep:
        task = ep.instruction
    assert any("\u4e00" <= ch <= "\u9fff" for ch in task)
    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    running = start_studio(folder / sample.name, port=free_port(), user="e2e")
    try:
        with browser_page(running.url, screenshot_dir=tmp_path / "shots") as page:
            wait_for_viser_scene(page, timeout_s=120, nodes=["/episode"])
            open_tab(page, "Review")
            element = page.get_by_text(f"task: {task}").first  # the Review tab's heading
            element.wait_for(timeout=30_000)
            distinct = element.evaluate(_JS_DISTINCT_GLYPHS, task[:4])
            assert distinct == 4, f"{4 - distinct} of the first 4 characters of {task!r} drew the same shape"
            screenshot_not_blank(page, tmp_path / "shots" / "task.png")
    finally:
        running.stop()


# each character drawn alone in the element's own font: with no font that has it, every one is the same box
_JS_DISTINCT_GLYPHS = """(el, text) => {
  const font = getComputedStyle(el).font;
  const shapes = new Set();
  for (const ch of text) {
    const c = document.createElement('canvas'); c.width = 64; c.height = 64;
    const ctx = c.getContext('2d'); ctx.font = font.replace(/\\d+(\\.\\d+)?px/, '40px'); ctx.fillText(ch, 4, 48);
    shapes.add(c.toDataURL());
  }
  return shapes.size;
}"""


def _frame_input(page):
    """The number box beside the timeline's Frame slider (where a reviewer types a frame)."""
    return gui_control(page, "Frame").locator("xpath=ancestor::div[3]").locator("input:not([type=hidden])").first


def test_a_reviewer_goes_through_a_folder_with_the_keyboard(sample: Path, tmp_path: Path) -> None:
    """Type a frame, flag it (F), needs work (W), next unreviewed episode (U), approve (A): all keys, in Chromium;
    the flag lands on the typed frame (65 + Enter once landed a flag on frame 0)."""
    require_browser()
    from robopaint_studio.app.server import start_studio
    from robopaint_studio.review.store import ReviewStore

    folder = tmp_path / "episodes"
    folder.mkdir()
    names = [sample.name, "episode_000001_000000_R3_S01_glove.hdf5"]
    for name in names:
        shutil.copy(sample, folder / name)
    running = start_studio(folder / names[0], port=free_port(), user="keys")
    ws = running.workstation
    try:
        assert ws.catalog_ready.wait(120)
        with browser_page(running.url, screenshot_dir=tmp_path / "shots", viewport=(1600, 1000)) as page:
            wait_for_viser_scene(page, timeout_s=120, nodes=["/episode"])
            box = _frame_input(page)
            box.click()
            box.fill("65")
            box.press("Enter")
            poll_until(lambda: ws.studio.frame == 65, timeout_s=20, what="the typed frame on the server")
            page.mouse.click(800, 600)  # out of the field, onto the 3D view: keys are shortcuts again
            page.keyboard.press("f")
            poll_until(lambda: [f.frame for f in ws.studio.review().flags] == [65], timeout_s=20, what="the flag")
            # the flag is a mark on the page's own slider (its mark labels), not only a value on the server: the
            # marks once never left the server (set as a plain Python attribute of viser's slider handle)
            page.locator(".mantine-Slider-markLabel", has_text="F").first.wait_for(state="attached", timeout=20_000)
            page.keyboard.press("w")
            poll_until(lambda: ws.studio.review().status == "needs_work", timeout_s=20, what="needs work")
            page.keyboard.press("u")
            poll_until(lambda: ws.studio.current.relative == names[1], timeout_s=120, what="the next episode")
            open_tab(page, "Review")
            page.get_by_text(names[1]).first.wait_for(timeout=30_000)  # the Review tab names it
            page.mouse.click(800, 600)
            page.keyboard.press("a")
            poll_until(lambda: ws.studio.review().status == "approved", timeout_s=20, what="the approval")
            screenshot_not_blank(page, tmp_path / "shots" / "keyboard.png")
    finally:
        running.stop()
    with ReviewStore.open(folder) as store:
        first, second = store.get(names[0]), store.get(names[1])
    assert first.status == "needs_work" and [(f.frame, f.label) for f in first.flags] == [(65, "check")]
    assert second.status == "approved" and second.status_by == "keys"
