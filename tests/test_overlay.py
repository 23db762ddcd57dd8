"""Overlays land where the camera model says, on synthetic cameras and on the sample's real decoded frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robopaint_studio.geometry import look_at
from robopaint_studio.overlay import CameraView, colormap_legend, draw_mesh_outline, draw_points, force_colors

K = np.array([[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]])


def _camera(dist=None) -> CameraView:
    return CameraView(look_at(eye=[0, -1, 0.5], target=[0, 0, 0.5]), K, np.zeros(5) if dist is None else dist,
                      320, 240)


def test_points_land_on_projection_with_distortion():
    cam = _camera(np.array([-0.2, 0.05, 0.001, -0.001, 0.0]))
    img = np.zeros((240, 320, 3), np.uint8)
    pts = np.array([[0.1, 0.0, 0.55], [-0.15, 0.1, 0.4]])
    draw_points(img, cam, pts, (255, 0, 0), radius=1)
    uv, _ = cam.project(pts)
    for u, v in uv:
        assert img[int(round(v)), int(round(u)), 0] == 255
    assert (img[..., 0] > 0).sum() < 40  # only the dots


def test_thumbnail_scale():
    cam = _camera()
    img = np.zeros((60, 80, 3), np.uint8)
    draw_points(img, cam, np.array([[0.0, 0.0, 0.5]]), (0, 255, 0), radius=1, scale=0.25)
    y, x = np.unravel_index(np.argmax(img[..., 1]), img.shape[:2])
    assert abs(x - 159.5 * 0.25) <= 1 and abs(y - 119.5 * 0.25) <= 1


def test_force_colormap_and_legend():
    c = force_colors(np.array([0.0, 0.5, 1.0, 7.0]), vmax=1.0)
    assert c.shape == (4, 3) and c.dtype == np.uint8
    np.testing.assert_array_equal(c[2], c[3])  # clipped at vmax
    assert not np.array_equal(c[0], c[2])
    legend = colormap_legend(height=100, vmax=1.0)
    assert legend.shape == (100, 16, 3)
    np.testing.assert_array_equal(legend[0, 0], c[2])
    np.testing.assert_array_equal(legend[-1, 0], c[0])


def test_mesh_outline_surrounds_projection():
    import trimesh

    cam = _camera()
    box = trimesh.creation.box(extents=[0.2, 0.2, 0.2])
    verts = box.vertices + [0, 0, 0.5]
    img = np.zeros((240, 320, 3), np.uint8)
    draw_mesh_outline(img, cam, verts, box.faces, (255, 255, 0), thickness=1)
    ys, xs = np.nonzero(img[..., 0])
    uv, _ = cam.project(verts)
    assert abs(xs.min() - uv[:, 0].min()) <= 2 and abs(xs.max() - uv[:, 0].max()) <= 2
    assert img[120, 160].sum() == 0  # the inside stays untouched


def test_glove_overlay_on_sample_frame(sample, tmp_path):
    """The right glove drawn onto a decoded sample frame; the picture is written for a person to look at."""
    import cv2

    from robopaint_studio.episode import open_episode
    from robopaint_studio.models.frames import T_WRIST_BASE
    from robopaint_studio.models.glove import GloveModel
    from robopaint_studio.overlay import draw_hand
    path = sample
    glove = GloveModel.load(side="right")
    with open_episode(path) as ep:
        cam = ep.camera("RGB_Camera5")
        i = ep.n_frames // 2
        k = int(cam.alignment().frame[i])
        frame = np.array(cam.video().frame(k))
        hand = ep.hands["right"]
        q = glove.q_from_named(hand.joints(i)[0], hand.joint_names)
        T_wrist = hand.T_world_wrist(i)[0]
        forces = np.concatenate([p.forces[0, :, 2] if p.forces is not None else np.zeros(0)
                                 for p in hand.tactile(i).values()])
        view = CameraView(cam.T_world_cam(), cam.K, cam.dist, cam.width, cam.height)
        out = draw_hand(frame.copy(), view, glove, q=q, T_world_base=T_wrist @ T_WRIST_BASE, T_world_wrist=T_wrist,
                        color=(255, 255, 0))
        changed = np.abs(out.astype(int) - frame).sum(axis=2) > 30
        assert changed.sum() > 50
        uv, _ = view.project((T_wrist @ T_WRIST_BASE)[:3, 3][None])
        ys, xs = np.nonzero(changed)
        # everything drawn is within a hand's reach of the projected glove base
        assert np.hypot(xs - uv[0, 0], ys - uv[0, 1]).max() < 0.5 * cam.width
        assert forces.size > 0
        out_dir = Path(tmp_path) / "overlays"
        out_dir.mkdir()
        cv2.imwrite(str(out_dir / "glove_overlay.png"), cv2.cvtColor(out, cv2.COLOR_RGB2BGR))
