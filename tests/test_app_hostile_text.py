"""End to end: text from a hostile episode folder and review store is shown as text and never run (issue 11,
stored XSS). A copy of the sample episode carries HTML in its task text, object names, a camera group name and
its own file name; a broken file sits in a folder named with HTML; the review store and the sidecar carry HTML
in a status preset, tags, a flag label and note, notes, reviewer names and a virtual view's name; more goes in
through the page's own fields (a tag, a flag label, a new view's name). Every tab is opened in a real headless
Chromium: no planted script ran in the page or in any frame, and the planted text is on the page, literally."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from tests.browser import (
    browser_page,
    click_button,
    free_port,
    gui_control,
    poll_until,
    require_browser,
    screenshot_not_blank,
    select_dropdown,
    wait_for_viser_scene,
)

pytestmark = pytest.mark.slow

# each sets window.__pwned if it ever becomes a live element; short enough for a tag and a user name (64)
IMG = '<img src=x onerror="window.__pwned=1">'
IFRAME = '<iframe srcdoc="<script>parent.__pwned=1</script>">'
#: a view or camera group name can hold no "/" (HDF5 path separator, file name): the ``<img>`` one
NO_SLASH = IMG


def _hostile_folder(sample: Path, tmp_path: Path) -> Path:
    """The served folder: the sample under a hostile file name, with HTML in its task text (``audio.attrs["txt"]``),
    both object names (one is quoted by an anomaly) and an unknown camera group; and an unreadable file in a
    folder named with HTML (its error quotes the path). Returns the episode's path."""
    folder = tmp_path / "episodes"
    folder.mkdir()
    path = folder / f"{NO_SLASH}_glove.hdf5"
    shutil.copy(sample, path)
    with h5py.File(path, "r+") as f:
        obs = f["dataset/observation"]
        obs["audio"].attrs["txt"] = f"{IFRAME} pour {IMG}"
        obs["obj0/data"].attrs["obj_name"] = IFRAME  # the sample's invalid-frames anomaly names this object
        obs["obj1/data"].attrs["obj_name"] = IMG
        obs["image"].create_group(NO_SLASH)
    (folder / NO_SLASH).mkdir()
    (folder / NO_SLASH / "broken.hdf5").write_bytes(b"not an HDF5 file")
    return path


def _plant_review(folder: Path, episode: str) -> None:
    """HTML in every text the review store keeps, written by reviewers with HTML names."""
    from robopaint_studio.review.store import ReviewStore

    with ReviewStore.open(folder) as store:
        store.set_status(episode, "needs_work", user=IMG, params_hash=f"{IMG}_x", preset=IFRAME)
        store.add_tag(episode, IMG, user=IFRAME)
        store.set_flag(episode, 3, label=IFRAME, note=IMG, user=IMG)
        store.set_notes(episode, IFRAME, user=IFRAME)


def _plant_view(episode: Path) -> None:
    """A virtual view with an HTML name in the episode's sidecar (the file beside it)."""
    from robopaint_studio.review.sidecar import EpisodeSidecar

    sidecar = EpisodeSidecar.load(episode)
    T = np.eye(4)
    T[:3, 3] = (0.0, -0.6, 0.5)
    K = np.array([[300.0, 0.0, 160.0], [0.0, 300.0, 90.0], [0.0, 0.0, 1.0]])
    sidecar.add_view(NO_SLASH, T_world_cam=T, K=K, width=320, height=180, created_by=IFRAME)
    sidecar.save()


def _open_tab(page, name: str) -> None:
    page.get_by_role("tab", name=name, exact=True).click()
    page.wait_for_timeout(300)


def _shown(page, text: str, *, timeout_s: float = 20.0) -> None:
    """``text`` is visible on the page as text (not dropped, not turned into elements); when it is not, a
    planted script that ran is the likelier why, and is what fails."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeoutError

    try:
        page.get_by_text(text, exact=False).filter(visible=True).first.wait_for(timeout=timeout_s * 1000)
    except PlaywrightTimeoutError:
        _assert_nothing_ran(page)
        raise


def _ran(page) -> dict[str, object]:
    """``window.__pwned`` of the page and of every frame in it (a srcdoc iframe's script sets its parent's)."""
    return {f"{i}: {f.url}": f.evaluate("() => window.__pwned ?? null") for i, f in enumerate(page.frames)}


def _assert_nothing_ran(page) -> None:
    ran = _ran(page)
    frames = page.locator("iframe").count()
    assert all(v is None for v in ran.values()) and frames == 0, f"planted script ran: {ran}; {frames} iframes"


def test_text_from_files_and_the_store_is_shown_never_run(sample: Path, tmp_path: Path) -> None:
    require_browser()
    from robopaint_studio.app.server import start_studio

    path = _hostile_folder(sample, tmp_path)
    _plant_review(path.parent, path.name)
    _plant_view(path)
    shots = tmp_path / "screenshots"
    running = start_studio(path, port=free_port(), user=IFRAME)  # this session's reviewer name too
    ws, studio = running.workstation, running.workstation.studio
    try:
        assert studio.current is not None and studio.current.relative == path.name
        assert ws.catalog_ready.wait(60)
        with browser_page(running.url, screenshot_dir=shots, viewport=(1600, 1000)) as page:
            wait_for_viser_scene(page, timeout_s=120, nodes=["/episode"])

            # Episodes: the table (file name, task, objects, the unreadable file) and the broken file's error
            _open_tab(page, "Episodes")
            _shown(page, f"{NO_SLASH}/broken.hdf5")
            _shown(page, f"{NO_SLASH} (open)")  # the file name
            _shown(page, IFRAME[:30])  # the task (cut to 40 characters) and the objects
            select_dropdown(page, "Episode", f"{NO_SLASH}/broken.hdf5")
            _shown(page, f"{NO_SLASH}/broken.hdf5 cannot be opened:")
            _shown(page, "expected a readable HDF5 file")
            screenshot_not_blank(page, shots / "episodes.png")

            # Review: the episode and its task, the decision (reviewer, preset), tags, flags, anomalies; more
            # text typed into the page's own fields
            _open_tab(page, "Review")
            _shown(page, f"task: {IFRAME} pour {IMG}")
            _shown(page, f"by {IMG} at")
            _shown(page, f"({IFRAME})")  # the decision's preset
            _shown(page, f"last edit by {IFRAME}")
            _shown(page, f"frame 3: {IFRAME} ({IMG})")
            _shown(page, f"object '{IFRAME}' invalid")  # an anomaly quoting the file's object name
            gui_control(page, "Tag").fill(IFRAME)
            click_button(page, "Add tag")
            _shown(page, f"tags: {IFRAME}, {IMG}")
            gui_control(page, "Flag label").fill(IMG)
            click_button(page, "Flag this frame (F)")
            _shown(page, f"frame 0: {IMG}")
            assert gui_control(page, "Notes").input_value() == IFRAME
            screenshot_not_blank(page, shots / "review.png")

            # Cameras: the planted view in the grid's checkboxes; a new view named in the page (selected at
            # once: its details show its name); the same name again: an error notification quoting it
            _open_tab(page, "Cameras")
            _shown(page, NO_SLASH)
            gui_control(page, "New view name").fill(IFRAME)
            click_button(page, "New view from the current viewport")
            poll_until(lambda: IFRAME in {c.name for c in studio.cameras()}, timeout_s=20, what="the new view")
            _shown(page, f"{IFRAME} (virtual)")
            gui_control(page, "New view name").fill(IFRAME)
            click_button(page, "New view from the current viewport")
            _shown(page, f"named {IFRAME!r} exists already")
            screenshot_not_blank(page, shots / "cameras.png")

            # the other tabs, and the painted preview of the new view (its status line names it)
            for tab in ("Tuning", "Robot", "3D key", "Timeline"):
                _open_tab(page, tab)
            select_dropdown(page, "Preview camera", IFRAME)
            poll_until(lambda: "painted in" in ws.preview_status.content, timeout_s=60, what="the painted preview")
            _shown(page, f"{IFRAME} over ")  # "<view> over <background>, frame N: painted in ..."
            screenshot_not_blank(page, shots / "timeline.png")

            # last (before the fix it showed, not ran): the decision's parameter hash from the store, in a code
            # font, shows neither markdown escapes nor entities
            _open_tab(page, "Review")
            page.locator("code").filter(has_text=f"{IMG}_x").first.wait_for(timeout=20_000)
            page.wait_for_timeout(1000)
            _assert_nothing_ran(page)
    finally:
        running.stop()
