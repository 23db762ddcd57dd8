"""A view's splat background (render.splat_plate): the aligned splat rendered for the view's exact camera, once;
from memory the second time, from the disk cache in a new painter, rendered again once the scene's similarity
changes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from robopaint_studio.render.splat_plate import MIN_DEPTH_ALPHA, SplatPlates, scene_identity
from robopaint_studio.splat import Similarity, SplatScene, render_splat
from tests.splat_rooms import S_WORLD_SPLAT, save_room, virtual_view, wall


def test_plate_is_the_aligned_splat_seen_from_the_view(tmp_path: Path) -> None:
    world = wall(y=1.0, x=(-1.5, 1.5), z=(-0.5, 1.5))
    scene = save_room(tmp_path, world)
    view = virtual_view()
    plate = SplatPlates(scene, cache=False).plate(view)
    direct = render_splat(world, camera=view)
    # the file holds the wall in the splat frame: only S_world_splat puts it back where it was (float32 round
    # trips reorder a few coplanar Gaussians at equal depth: a few levels at some pixels)
    diff = np.abs(plate.rgb.astype(int) - direct.rgb_uint8().astype(int))
    print(f"plate vs direct render: max {diff.max()}, mean {diff.mean():.4f} levels")
    assert diff.max() <= 8 and diff.mean() < 0.1
    covered = direct.alpha >= MIN_DEPTH_ALPHA
    assert 0.2 < covered.mean() < 0.9  # the wall fills part of the view: both cases are tested
    cam_z = 3.5 * (view.T_world_cam[:3, 2] @ np.array([0.0, 1.0, 0.0]))  # the wall is 3.5 m from the eye along y
    np.testing.assert_allclose(plate.depth[covered], cam_z, rtol=0.05)
    assert np.isinf(plate.depth[~covered]).all()


def test_cache_in_memory_on_disk_and_invalidated_by_a_new_similarity(tmp_path: Path) -> None:
    scene = save_room(tmp_path / "room", wall(y=1.0, x=(-1.5, 1.5), z=(-0.5, 1.5)))
    view = virtual_view(width=96, height=72, f=72.0)
    plates = SplatPlates(scene)
    first = plates.plate(view)
    assert plates.renders == 1 and plates.cache_path(view).is_file()
    assert plates.plate(view) is first and plates.renders == 1  # the same plate, not rendered again
    written = plates.cache_path(view).stat().st_mtime_ns

    again = SplatPlates(SplatScene.load(tmp_path / "room" / "splat_scene.json"))
    from_disk = again.plate(view)
    assert again.renders == 0 and again.cache_path(view) == plates.cache_path(view)
    np.testing.assert_array_equal(from_disk.rgb, first.rgb)
    np.testing.assert_array_equal(from_disk.depth, first.depth)
    assert plates.cache_path(view).stat().st_mtime_ns == written  # read, not rewritten

    # another view of the same scene is another plate
    T_world_moved = view.T_world_cam.copy()
    T_world_moved[2, 3] += 0.1
    moved = view.with_pose(T_world_moved)
    assert again.cache_path(moved) != again.cache_path(view)

    # re-aligned: a new similarity gives new keys and a new render, showing the wall where it now is
    S = Similarity(scale=S_WORLD_SPLAT.scale, rotation=Rotation.from_euler("z", 40, degrees=True).as_matrix(),
                   translation=S_WORLD_SPLAT.translation)  # fmt: skip
    realigned = SplatScene(splat=scene.splat, S_world_splat=S).save(tmp_path / "room")
    assert scene_identity(realigned) != scene_identity(scene)
    fresh = SplatPlates(SplatScene.load(tmp_path / "room" / "splat_scene.json"))
    plate = fresh.plate(view)
    assert fresh.renders == 1 and fresh.cache_path(view) != plates.cache_path(view)
    assert np.abs(plate.rgb.astype(int) - first.rgb.astype(int)).max() > 20
