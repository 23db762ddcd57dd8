"""The sample's retargeted right hand replayed on the default UR5: a base placed by the default heuristic
reaches the demonstration, and every frame poses the arm, the hand and the objects."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def playback(episode, models):
    from robopaint_studio.episode import estimate_table_pose
    from robopaint_studio.geometry import invert_transform
    from robopaint_studio.render.placement import default_T_world_robotbase
    from robopaint_studio.render.playback import RobotPlayback, object_meshes
    from robopaint_studio.render.robot import RobotScene
    from robopaint_studio.retarget.jobs import RetargetSession
    from robopaint_studio.retarget.params import RetargetParams

    session = RetargetSession(episode, sides=["right"])
    solution = session.solve_episode(RetargetParams())["right"]
    T_table = estimate_table_pose(episode)
    T_base = default_T_world_robotbase(T_table, solution.T_world_wrist[:, :3, 3])
    scene = RobotScene.build(objects=object_meshes(models), table=(T_table, (1.2, 0.8, 0.05)),
                             T_robotbase_world=invert_transform(T_base))  # fmt: skip
    return RobotPlayback.solve(scene, episode, solution), T_base


def test_default_base_reaches_the_demonstration(playback) -> None:
    pb, T_base = playback
    assert pb.n_frames == len(pb.q_hand) and pb.arm.q.shape == (pb.n_frames, pb.scene.n_arm)
    # the rest are frames where the retargeted wrist moves faster than the UR5's joint speed limits allow
    assert pb.arm.reachable.mean() > 0.85
    ok = pb.arm.reachable
    assert np.median(pb.arm.pos_err_m[ok]) < 1e-3
    np.testing.assert_allclose(pb.scene.T_world_robotbase, T_base, atol=1e-9)


def test_set_frame_poses_wrist_and_objects(playback) -> None:
    pb, _ = playback
    from robopaint_studio.render.robot import OBJECT_PREFIX, WRIST_SITE

    for i in (0, pb.n_frames // 2, pb.n_frames - 1):
        pb.set_frame(i)
        if pb.arm.reachable[i]:
            np.testing.assert_allclose(pb.scene.T_world_site(WRIST_SITE)[:3, 3], pb.T_world_wrist[i, :3, 3], atol=5e-3)
        for name, T in pb.T_world_objects.items():
            if pb.objects_valid[name][i]:
                np.testing.assert_allclose(pb.scene.T_world_body(OBJECT_PREFIX + name)[:3, 3], T[i, :3, 3], atol=1e-6)


def _lab(rgb: np.ndarray) -> np.ndarray:
    """(n, 3) uint8 RGB -> (n, 3) float CIE Lab (L 0..100)."""
    import cv2

    return cv2.cvtColor(rgb.reshape(-1, 1, 3).astype(np.float32) / 255.0, cv2.COLOR_RGB2LAB).reshape(-1, 3)


@pytest.mark.parametrize("camera", ["RGB_Camera0", "RGB_Camera2"])
def test_objects_are_painted_as_the_cameras_see_them(playback, episode, camera) -> None:
    """The sample's bottle (a mesh without colour; the sample renders it green) painted into a real camera at
    the first frame (the hands far from it) has the colour the camera sees there, not a made-up one."""
    import cv2

    from robopaint_studio.overlay.compose import aligned_video_frame
    from robopaint_studio.render.preview import Painter

    pb, _ = playback
    cam = episode.camera(camera)
    view = cam.camera()
    painter = Painter(episode, pb, max_width=None)
    try:
        painted = painter.frame(0, view)
        seg = painter.renderer.render(pb.scene.data, view, rgb=False, segmentation=True).segmentation
    finally:
        painter.close()
    # the bottle's own pixels, not its anti-aliased edge (nor the robot in front of it: segmentation of all)
    bottle = np.isin(seg, sorted(pb.scene.object_geom_ids["bottle"])).astype(np.uint8)
    bottle = cv2.erode(bottle, np.ones((5, 5), np.uint8)).astype(bool)
    assert bottle.sum() > 200
    real = np.asarray(cam.video().frame(aligned_video_frame(cam, 0)))
    seen, drawn = np.median(_lab(real[bottle]), axis=0), np.median(_lab(painted[bottle]), axis=0)
    delta_e = float(np.linalg.norm(seen - drawn))
    hue = np.degrees(np.arctan2(seen[2], seen[1]) - np.arctan2(drawn[2], drawn[1]))
    print(f"{camera}: camera Lab {seen.round(1)}, painted Lab {drawn.round(1)}, dE {delta_e:.1f}")
    assert delta_e < 10.0, (seen, drawn)
    assert abs((hue + 180) % 360 - 180) < 15.0
