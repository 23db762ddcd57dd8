"""Overlays land where the camera model says, on synthetic cameras and on the sample's real decoded frames."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np

from robopaint_studio.camera import Camera
from robopaint_studio.geometry import look_at, make_transform
from robopaint_studio.overlay import (
    colormap_legend,
    draw_axes,
    draw_mesh_outline,
    draw_points,
    draw_segments,
    draw_skeleton,
    force_colors,
)

K = np.array([[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]])


def _camera(dist: np.ndarray | None = None) -> Camera:
    """320 x 240 camera 1 m in front of (0, 0, 0.5) looking along +y: world x -> +u, world z -> -v."""
    T = look_at(eye=[0, -1, 0.5], target=[0, 0, 0.5])
    return Camera(name="synthetic", kind="virtual", T_world_cam=T, K=K, dist=np.zeros(5) if dist is None else dist,
                  width=320, height=240)


def _pixel(cam: Camera, point: list[float]) -> tuple[int, int]:
    uv, _ = cam.project(np.array([point]))
    u, v = np.round(uv[0]).astype(int)
    return int(u), int(v)


def test_points_land_on_projection_with_distortion():
    cam = _camera(np.array([-0.2, 0.05, 0.001, -0.001, 0.0]))
    img = np.zeros((240, 320, 3), np.uint8)
    pts = np.array([[0.1, 0.0, 0.55], [-0.15, 0.1, 0.4]])
    draw_points(img, cam, pts, (255, 0, 0), radius=1)
    uv, _ = cam.project(pts)
    for u, v in uv:
        assert img[int(round(v)), int(round(u)), 0] == 255
    assert (img[..., 0] > 0).sum() < 40  # only the dots


def test_points_per_point_colours_and_hidden_points():
    cam = _camera()
    img = np.zeros((240, 320, 3), np.uint8)
    pts = np.array([[0.0, 0.0, 0.5], [0.1, 0.0, 0.5], [0.0, -2.0, 0.5]])  # the last behind the camera
    colors = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], np.uint8)
    draw_points(img, cam, pts, colors, radius=2)
    for p, c in zip(pts[:2], colors[:2], strict=True):
        u, v = _pixel(cam, list(p))
        np.testing.assert_array_equal(img[v, u], c)
    assert not img[..., 2].any()
    draw_points(img, cam, pts[2:], colors[2:], radius=2)  # nothing visible: nothing drawn, no error
    assert not img[..., 2].any()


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
    assert legend.shape == (100, 16, 3) and legend.dtype == np.uint8
    np.testing.assert_array_equal(legend[0, 0], c[2])
    np.testing.assert_array_equal(legend[-1, 0], c[0])


def test_force_colors_are_the_colormap_table():
    """The cached table gives OpenCV's colormap, RGB, at round(255 v / vmax), as building it per call did."""
    values = np.array([-1.0, 0.0, 0.3, 1.1, 2.0, 2.5, np.nan])
    for colormap in (cv2.COLORMAP_TURBO, cv2.COLORMAP_JET):
        lut = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], colormap)[:, 0, ::-1]
        idx = np.round(np.clip(np.nan_to_num(values) / 2.0, 0, 1) * 255).astype(int)
        out = force_colors(values, vmax=2.0, colormap=colormap)
        np.testing.assert_array_equal(out, lut[idx])
        out[:] = 0  # the result is the caller's, not the cached table
        np.testing.assert_array_equal(force_colors(values, vmax=2.0, colormap=colormap), lut[idx])


def test_segments_batched_and_skipped_behind_camera():
    cam = _camera()
    img = np.zeros((240, 320, 3), np.uint8)
    starts = np.array([[-0.1, 0.0, 0.5], [0.0, 0.0, 0.6], [0.0, -2.0, 0.5]])
    ends = np.array([[0.1, 0.0, 0.5], [0.0, 0.0, 0.7], [0.0, 0.0, 0.5]])  # the last starts behind the camera
    draw_segments(img, cam, starts, ends, (255, 255, 255), thickness=1)
    u, v = _pixel(cam, [0.0, 0.0, 0.5])
    assert img[v, u - 20 : u + 21, 0].min() > 100  # the first segment, horizontal through the centre
    u, v = _pixel(cam, [0.0, 0.0, 0.65])
    assert img[v - 10 : v + 11, u, 0].min() > 100  # the second, vertical
    assert not img[125:].any()  # nothing from the third (it would run below the centre line)
    assert draw_segments(img, cam, np.zeros((0, 3)), np.zeros((0, 3)), (1, 2, 3)) is img


def test_skeleton_lines_and_joint_dots():
    cam = _camera()
    img = np.zeros((240, 320, 3), np.uint8)
    joints = np.array([[0.0, 0.0, 0.5], [0.1, 0.0, 0.5], [0.1, 0.0, 0.6], [0.3, 0.0, 0.3]])
    draw_skeleton(img, cam, joints, np.array([[0, 1], [1, 2]]), (0, 255, 0), thickness=2)
    for p in joints[:3]:
        u, v = _pixel(cam, list(p))
        np.testing.assert_array_equal(img[v, u], (0, 255, 0))  # a dot on each joint of an edge
    u, v = _pixel(cam, list(joints[3]))
    assert not img[v - 3 : v + 4, u - 3 : u + 4].any()  # a joint on no edge gets no dot
    u, v = _pixel(cam, [0.05, 0.0, 0.5])
    assert img[v, u, 1] > 100  # the line between the first two


def test_axes_one_frame_or_several():
    cam = _camera()
    one = np.zeros((240, 320, 3), np.uint8)
    T = make_transform(np.eye(3), [0.0, 0.0, 0.5])
    draw_axes(one, cam, T, length=0.1, thickness=1)
    u, v = _pixel(cam, [0.1, 0.0, 0.5])  # the x axis' tip: red
    patch = one[v - 1 : v + 2, u - 1 : u + 2].astype(int)
    assert ((patch[..., 0] > 150) & (patch[..., 1] < 120)).any()
    u, v = _pixel(cam, [0.0, 0.0, 0.6])  # the z axis' tip: blue
    patch = one[v - 1 : v + 2, u - 1 : u + 2].astype(int)
    assert ((patch[..., 2] > 150) & (patch[..., 0] < 120)).any()
    both = np.zeros_like(one)
    T2 = make_transform(np.eye(3), [-0.2, 0.0, 0.4])
    draw_axes(both, cam, np.stack([T, T2]), length=np.array([0.1, 0.05]), thickness=1)
    only2 = draw_axes(np.zeros_like(one), cam, T2, length=0.05, thickness=1)
    np.testing.assert_array_equal(both, np.maximum(one, only2))  # disjoint: each frame as drawn alone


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
    # a closed, outward-wound mesh: its front faces alone give the same silhouette
    front = draw_mesh_outline(np.zeros_like(img), cam, verts, box.faces, (255, 255, 0), thickness=1,
                              front_faces_only=True)  # fmt: skip
    np.testing.assert_array_equal(front, img)
    # one triangle: drawn with one winding, culled with the other
    tri = np.array([[-0.1, 0.0, 0.4], [0.1, 0.0, 0.4], [0.0, 0.0, 0.6]])
    drawn = [
        draw_mesh_outline(np.zeros_like(img), cam, tri, f, (255, 255, 0), front_faces_only=True).any()
        for f in (np.array([[0, 1, 2]]), np.array([[0, 2, 1]]))
    ]
    assert sorted(drawn) == [False, True]


def test_glove_overlay_on_sample_frame(sample, tmp_path):
    """The right glove (skeleton, taxels, wrist axes) drawn onto a decoded sample frame; the picture is written
    for a person to look at."""
    from robopaint_studio.episode import open_episode
    from robopaint_studio.overlay import OverlayLayers, OverlayModels, compose_camera_view, frame_geometry

    with open_episode(sample) as ep:
        cam = ep.camera("RGB_Camera5")
        i = ep.n_frames // 2
        frame = cam.video().frame(int(cam.alignment().frame[i]))
        geom = frame_geometry(ep, i, models=OverlayModels.for_episode(ep))
        geom = dataclasses.replace(geom, gloves={"right": geom.gloves["right"]}, dexh13={}, objects=())
        glove = geom.gloves["right"]
        view = cam.camera()
        layers = OverlayLayers.only("glove_skeleton", "glove_taxels", "wrist_axes")
        out = compose_camera_view(frame, view, geom, layers=layers, taxel_min_force=0.0)
        changed = np.abs(out.astype(int) - frame).sum(axis=2) > 30
        assert changed.sum() > 50
        uv, _ = view.project(glove.T_world_base[:3, 3][None])
        ys, xs = np.nonzero(changed)
        # everything drawn is within a hand's reach of the projected glove base
        assert np.hypot(xs - uv[0, 0], ys - uv[0, 1]).max() < 0.5 * cam.width
        assert glove.taxel_forces.size == len(glove.taxels) > 0
        out_dir = Path(tmp_path) / "overlays"
        out_dir.mkdir()
        cv2.imwrite(str(out_dir / "glove_overlay.png"), cv2.cvtColor(out, cv2.COLOR_RGB2BGR))
