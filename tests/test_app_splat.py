"""The room's splat in the workstation (app.workstation.splat), on a real viser server serving a copy of the
short sample with a splat scene beside it: shown in the world frame, capped, toggled; without a scene the
controls say so."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from tests.browser import free_port
from tests.splat_rooms import save_room, wall
from tests.test_app_workstation import wait_for


def _serve(episode: Path):
    from robopaint_studio.app.server import start_studio

    running = start_studio(episode, port=free_port(), user="tester")
    wait_for(lambda: running.workstation.studio.current is not None and running.workstation.last_view is not None,
             what="the episode to open")  # fmt: skip
    return running


def test_the_splat_is_shown_capped_and_toggled(short_sample: Path, tmp_path: Path) -> None:
    folder = tmp_path / "room"
    folder.mkdir()
    shutil.copy(short_sample, folder / short_sample.name)
    world = wall(y=1.0, x=(-1.0, 1.0), z=(0.0, 1.0), spacing=0.04)  # 51 x 26 Gaussians
    save_room(folder, world)
    running = _serve(folder / short_sample.name)
    try:
        ws = running.workstation
        h = ws.splat_controls
        wait_for(lambda: ws.splat_node is not None, what="the splat node")
        node = ws.splat_node
        assert node is not None and node.buffer.shape[0] == len(world) and not h.show.disabled
        centers = np.ascontiguousarray(node.buffer[:, :3]).view(np.float32)
        # in the world: the similarity applied (the file holds them in the splat's own frame)
        np.testing.assert_allclose(centers[:, 1], 1.0, atol=1e-4)
        assert f"{len(world):,} of {len(world):,} Gaussians shown" in h.status.content

        h.cap.value = 300
        wait_for(lambda: ws.splat_node is not None and ws.splat_node.buffer.shape[0] == 300, what="the cap")
        assert f"300 of {len(world):,} Gaussians shown" in h.status.content

        h.show.value = False
        wait_for(lambda: ws.splat_node is None, what="the splat removed")
        assert "hidden" in h.status.content
        h.show.value = True
        wait_for(lambda: ws.splat_node is not None, what="the splat shown again")
        assert ws.splat_node is not None and ws.splat_node.buffer.shape[0] == 300
    finally:
        running.stop()


def test_without_a_scene_the_controls_say_so(short_sample: Path, tmp_path: Path) -> None:
    shutil.copy(short_sample, tmp_path / short_sample.name)
    running = _serve(tmp_path / short_sample.name)
    try:
        ws = running.workstation
        wait_for(lambda: "No splat scene" in ws.splat_controls.status.content, what="the status")
        assert ws.splat_node is None and ws.splat_controls.show.disabled and ws.splat_controls.cap.disabled
    finally:
        running.stop()
