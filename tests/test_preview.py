"""The Painter over a room's splat scene (render.preview): a virtual view is the splat render wherever the robot
is not (the MuJoCo table is not drawn: the splat has the real one), shows the robot in front of a splat wall,
and hides it behind a wall placed between the camera and the robot; the plate is rendered once per view."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.splat_rooms import save_room, virtual_view, wall


@pytest.fixture(scope="module")
def opened(short_sample: Path):
    from robopaint_studio.episode import open_episode

    with open_episode(short_sample) as episode:
        yield episode


@pytest.fixture(scope="module")
def playback():
    """A UR5 with the DexH13 at the world origin, straight out (all joints 0), on a table whose top is at z = 0:
    a real MuJoCo scene, posed without retargeting (the painting is what is tested)."""
    from robopaint_studio.render.arm_ik import ArmTrajectory
    from robopaint_studio.render.playback import TABLE_SIZE, RobotPlayback
    from robopaint_studio.render.robot import RobotScene

    T_world_table = np.eye(4)
    T_world_table[:3, 3] = (0.0, 0.3, 0.0)
    scene = RobotScene.build(table=(T_world_table, TABLE_SIZE))
    n = 2
    arm = ArmTrajectory(q=np.zeros((n, scene.n_arm)), pos_err_m=np.zeros(n), rot_err_rad=np.zeros(n),
                        reachable=np.ones(n, dtype=bool))  # fmt: skip
    return RobotPlayback(scene, np.zeros((n, 16)), np.tile(np.eye(4), (n, 1, 1)), arm, {}, {})


def _robot_mask(painter, playback, view) -> np.ndarray:
    from robopaint_studio.render.preview import PAINTED_OVER_REAL

    playback.set_frame(0)
    r = painter.renderer.render(playback.scene.data, view, rgb=True, depth=True, groups=PAINTED_OVER_REAL)
    return r.drawn, r.rgb


def test_virtual_view_over_a_splat_wall_behind_the_robot(opened, playback, tmp_path: Path) -> None:
    from robopaint_studio.render.preview import Painter

    scene = save_room(tmp_path, wall(y=1.0, x=(-1.5, 1.5), z=(-0.5, 1.5)))
    view = virtual_view()
    painter = Painter(opened, playback, max_width=None, splat_scene=scene)
    try:
        assert painter.background_kind(view) == "splat"
        image = painter.frame(0, view)
        plate = painter.splat_plate(view)
        drawn, robot_rgb = _robot_mask(painter, playback, view)
        painter.frame(1, view)
        assert painter.splat_plates is not None and painter.splat_plates.renders == 1  # once per view
    finally:
        painter.close()
    assert drawn.sum() > 200  # the robot is in the view
    near_robot = cv2.dilate(drawn.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    # everywhere else the splat's exact pixels: no MuJoCo table (it stands in view, under the robot)
    np.testing.assert_array_equal(image[~near_robot], plate.rgb[~near_robot])
    inside = cv2.erode(drawn.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert inside.sum() > 100
    assert np.abs(image[inside].astype(int) - robot_rgb[inside].astype(int)).max() <= 1
    assert np.abs(image[inside].astype(int) - plate.rgb[inside].astype(int)).mean() > 10  # the robot shows


def test_a_splat_wall_between_camera_and_robot_hides_it(opened, playback, tmp_path: Path) -> None:
    from robopaint_studio.render.preview import Painter

    scene = save_room(tmp_path, wall(y=-1.5, x=(-1.0, 1.0), z=(-0.3, 1.3), spacing=0.025))
    view = virtual_view()
    painter = Painter(opened, playback, max_width=None, splat_scene=scene)
    try:
        image = painter.frame(0, view)
        plate = painter.splat_plate(view)
        drawn, _ = _robot_mask(painter, playback, view)
    finally:
        painter.close()
    assert drawn.sum() > 200 and np.isfinite(plate.depth).all()  # the robot is there, behind the wall
    np.testing.assert_array_equal(image, plate.rgb)


def test_the_choice_per_view(opened, playback, tmp_path: Path) -> None:
    """A calibrated camera keeps its clean plate unless the splat is chosen; without a scene a virtual view is
    painted over the RGB-D static scene, and the splat asked for is refused."""
    from robopaint_studio.render.background_choice import BackgroundError
    from robopaint_studio.render.preview import Painter

    view = virtual_view()
    camera = opened.camera("RGB_Camera0").camera()
    painter = Painter(opened, playback, max_width=None, splat_scene=None)
    try:
        assert painter.background_kind(view) == "rgbd" and painter.background_kind(camera) == "clean_plate"
    finally:
        painter.close()
    scene = save_room(tmp_path, wall(y=1.0, x=(-1.5, 1.5), z=(-0.5, 1.5)))
    painter = Painter(opened, playback, max_width=None, splat_scene=scene)
    try:
        assert painter.background_kind(camera) == "clean_plate"
        painter.background_choice = "splat"
        assert painter.background_kind(camera) == "splat" and painter.background_kind(view) == "splat"
    finally:
        painter.close()
    painter = Painter(opened, playback, max_width=None, splat_scene=None, background_choice="splat")
    try:
        with pytest.raises(BackgroundError, match="no splat scene"):
            painter.frame(0, view)
    finally:
        painter.close()
