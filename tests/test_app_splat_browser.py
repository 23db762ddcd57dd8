"""The room's splat as a reviewer sees it: the workstation serving the short sample with a splat scene beside it,
driven in headless Chromium. The splat is a magenta box of Gaussians round the whole scene, so wherever the
3D view looks its background is the splat: shown, the canvas is mostly magenta; unticked, none is left."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from robopaint_studio.splat import SH_C0, GaussianSplat
from tests.browser import (
    browser_page,
    free_port,
    poll_until,
    require_browser,
    scene_image,
    set_checkbox,
    wait_for_viser_scene,
)
from tests.splat_rooms import save_room

MAGENTA = np.array([1.0, 0.0, 1.0])


def magenta_box(*, half: float = 6.0, spacing: float = 0.3) -> GaussianSplat:
    """Round Gaussians on the six faces of a cube of half-size ``half`` (world metres) about the origin."""
    ticks = np.arange(-half, half + 1e-9, spacing)
    u, v = (a.ravel() for a in np.meshgrid(ticks, ticks))
    faces = []
    for axis in range(3):
        for side in (-half, half):
            face = np.empty((u.size, 3))
            face[:, axis] = side
            face[:, [k for k in range(3) if k != axis]] = np.stack([u, v], axis=1)
            faces.append(face)
    positions = np.concatenate(faces)
    n = len(positions)
    return GaussianSplat(positions=positions, scales=np.full((n, 3), 0.7 * spacing),
                         rotations_wxyz=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), opacities=np.full(n, 0.99),
                         sh=np.tile((MAGENTA - 0.5) / SH_C0, (n, 1, 1)))  # fmt: skip


def _magenta_fraction(img: np.ndarray) -> float:
    r, g, b = (img[..., k].astype(np.int32) for k in range(3))
    return float(((r > 170) & (b > 170) & (g < 100)).mean())


def test_the_splat_shows_in_the_browser_and_the_toggle_hides_it(short_sample: Path, tmp_path: Path) -> None:
    require_browser()
    from robopaint_studio.app.server import start_studio

    folder = tmp_path / "room"
    folder.mkdir()
    shutil.copy(short_sample, folder / short_sample.name)
    box = magenta_box()
    save_room(folder, box)
    running = start_studio(folder / short_sample.name, port=free_port(), user="tester")
    shots = tmp_path / "shots"
    try:
        ws = running.workstation
        poll_until(lambda: ws.splat_node is not None, timeout_s=120, what="the splat node")
        with browser_page(running.url, screenshot_dir=shots) as page:
            wait_for_viser_scene(page, timeout_s=120, nodes=["/episode"])
            shown = poll_until(lambda: _magenta_fraction(scene_image(page)) > 0.3 or None, timeout_s=90,
                               what="the splat drawn in the 3D view", interval_s=1.0)  # fmt: skip
            assert shown
            before = _magenta_fraction(scene_image(page, shots / "splat_shown.png"))
            page.get_by_role("tab", name="Cameras", exact=True).click()
            set_checkbox(page, "Show room splat", False)
            poll_until(lambda: _magenta_fraction(scene_image(page)) < 0.01 or None, timeout_s=30,
                       what="the splat gone from the 3D view", interval_s=0.5)  # fmt: skip
            after = _magenta_fraction(scene_image(page, shots / "splat_hidden.png"))
            print(f"[splat] magenta {before:.1%} of the 3D view shown, {after:.1%} hidden ({len(box):,} Gaussians)")
            assert ws.splat_node is None and "hidden" in ws.splat_controls.status.content
    finally:
        running.stop()
