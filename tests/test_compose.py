"""Camera overlays on the sample's decoded frames: drawn where the camera model projects, only when their layer
is on; thumbnails sized and aligned as asked; placeholders for cameras without video."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robopaint_studio.episode import Episode
from robopaint_studio.geometry import project_points
from robopaint_studio.overlay.compose import (
    OverlayLayers,
    compose_camera_view,
    placeholder_image,
    render_camera_thumbnail,
    thumbnail_size,
)
from robopaint_studio.overlay.draw import force_colors
from robopaint_studio.overlay.frame_geometry import DexPose, FrameGeometry, frame_geometry
from robopaint_studio.overlay.overlay_models import OverlayModels

CAMERA = "RGB_Camera5"



@pytest.fixture(scope="module")
def frame(episode: Episode) -> int:
    """The frame where the right glove presses hardest."""
    rows = episode.hands["right"].tactile()
    return int(np.argmax(sum(p.total for p in rows.values())))


@pytest.fixture(scope="module")
def geometry(episode: Episode, models: OverlayModels, frame: int) -> FrameGeometry:
    T = episode.hands["right"].T_world_wrist(frame)[0].copy()
    T[:3, 3] += [0.0, -0.04, 0.0]
    return frame_geometry(episode, frame, models=models, solution={"right": DexPose(np.full(16, 0.3), T)})


@pytest.fixture(scope="module")
def image(episode: Episode, frame: int) -> np.ndarray:
    """The bare (read-only) decoded frame of CAMERA aligned to ``frame``, at its full 480 px."""
    cam = episode.camera(CAMERA)
    return cam.video().frame(int(cam.alignment().frame[frame]))


def _pixel_uv(episode: Episode, point: np.ndarray, scale: float = 1.0) -> tuple[int, int]:
    cam = episode.camera(CAMERA)
    uv, depth = project_points(point[None], T_world_cam=cam.camera().T_world_cam, K=cam.K, dist=cam.dist)
    assert depth[0] > 0
    u, v = np.round(uv[0] * scale).astype(int)
    assert 0 <= u < cam.width * scale and 0 <= v < cam.height * scale, "pick a camera that sees the wrist"
    return int(u), int(v)


def _changed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > 0


def test_wrist_axes_where_projected_and_only_when_on(
    episode: Episode, geometry: FrameGeometry, image: np.ndarray
) -> None:
    view = episode.camera(CAMERA).camera()
    right_only = dataclasses.replace(geometry, gloves={"right": geometry.gloves["right"]}, dexh13={})
    T = geometry.gloves["right"].T_world_wrist
    u, v = _pixel_uv(episode, T[:3, 3])
    on = compose_camera_view(image, view, right_only, layers=OverlayLayers.only("wrist_axes"))
    off = compose_camera_view(image, view, geometry, layers=OverlayLayers.none())
    assert not image.flags.writeable and on.shape == image.shape and on.dtype == np.uint8
    np.testing.assert_array_equal(off, image)  # nothing drawn with every layer off
    changed = _changed(on, image)
    assert changed[v - 2 : v + 3, u - 2 : u + 3].any()  # the axes start at the projected wrist
    ys, xs = np.nonzero(changed)
    assert np.hypot(xs - u, ys - v).max() < 60  # and stay within a few centimetres of it
    # the x axis (red) ends where its tip projects
    tu, tv = _pixel_uv(episode, T[:3, 3] + 0.05 * T[:3, 0])
    patch = on[tv - 2 : tv + 3, tu - 2 : tu + 3].astype(int)
    assert ((patch[..., 0] > 150) & (patch[..., 1] < 120)).any()


def test_taxels_coloured_by_force(episode: Episode, geometry: FrameGeometry, image: np.ndarray) -> None:
    view = episode.camera(CAMERA).camera()
    hand = geometry.gloves["right"]
    out = compose_camera_view(image, view, geometry, layers=OverlayLayers.only("glove_taxels"), taxel_min_force=0.0)
    k = int(np.argmax(hand.taxel_forces))  # drawn last: its own colour sits on its pixel
    u, v = _pixel_uv(episode, hand.taxels[k])
    np.testing.assert_array_equal(out[v, u], force_colors(hand.taxel_forces[k : k + 1], vmax=1.0)[0])
    few = compose_camera_view(image, view, geometry, layers=OverlayLayers.only("glove_taxels"), taxel_min_force=0.5)
    assert 0 < _changed(few, image).sum() < _changed(out, image).sum()


def test_layers_draw_near_their_geometry(episode: Episode, geometry: FrameGeometry, image: np.ndarray) -> None:
    view = episode.camera(CAMERA).camera()
    cases = {
        "glove_outline": geometry.gloves["right"].T_world_base[:3, 3],
        "glove_skeleton": geometry.gloves["right"].T_world_base[:3, 3],
        "dex_skeleton": geometry.dexh13["right"].T_world_base[:3, 3],
        "dex_outline": geometry.dexh13["right"].T_world_base[:3, 3],
        "object_outline": next(o for o in geometry.objects if o.valid).T_world_obj[:3, 3],
    }
    for layer, anchor in cases.items():
        out = compose_camera_view(image, view, geometry, layers=OverlayLayers.only(layer))
        ys, xs = np.nonzero(_changed(out, image))
        assert len(xs) > 20, layer
        u, v = _pixel_uv(episode, anchor)
        assert np.hypot(xs - u, ys - v).min() < 40, layer
    corr = compose_camera_view(image, view, geometry, layers=OverlayLayers.only("correspondence"))
    assert _changed(corr, image).sum() > 0
    legend = compose_camera_view(image, view, geometry, layers=OverlayLayers.only("force_legend", "glove_taxels"))
    taxels = compose_camera_view(image, view, geometry, layers=OverlayLayers.only("glove_taxels"))
    w = image.shape[1]
    assert _changed(legend, taxels)[:, int(0.9 * w) :].sum() > 100  # the colour bar at the right edge


def test_thumbnail_size_alignment_and_scale(
    episode: Episode, geometry: FrameGeometry, frame: int, image: np.ndarray
) -> None:
    small = render_camera_thumbnail(episode, CAMERA, frame, geometry, max_width=200, layers=OverlayLayers.none())
    assert small.shape == (125, 200, 3) and small.dtype == np.uint8
    assert thumbnail_size(480, 300, max_width=200) == (200, 125)
    native = render_camera_thumbnail(episode, CAMERA, frame, None, max_width=640)
    np.testing.assert_array_equal(native, image)  # never upscaled; the aligned video frame
    # overlays on a thumbnail land at the projected point scaled to the thumbnail
    thumb = render_camera_thumbnail(episode, CAMERA, frame, geometry, max_width=240,
                                    layers=OverlayLayers.only("wrist_axes"))  # fmt: skip
    bare = render_camera_thumbnail(episode, CAMERA, frame, geometry, max_width=240, layers=OverlayLayers.none())
    u, v = _pixel_uv(episode, geometry.gloves["right"].T_world_wrist[:3, 3], scale=0.5)
    assert _changed(thumb, bare)[v - 2 : v + 3, u - 2 : u + 3].any()


def test_placeholders_for_cameras_without_video(episode: Episode, geometry: FrameGeometry, frame: int) -> None:
    depth = render_camera_thumbnail(episode, "RGBD_0/depth", frame, geometry, max_width=640)
    color = episode.camera("RGBD_0/color")
    assert depth.shape == (color.height, color.width, 3) and depth.dtype == np.uint8
    assert len(np.unique(depth.reshape(-1, 3), axis=0)) > 2  # a card with text, not a blank
    no_video = dataclasses.replace(color, name="RGBD_0/missing", paths=dataclasses.replace(color.paths, data=None))
    card = render_camera_thumbnail(episode, no_video, frame, geometry, max_width=160)
    assert card.shape == (90, 160, 3)
    with pytest.raises(KeyError):
        render_camera_thumbnail(episode, "RGB_Camera99", frame, geometry)
    assert placeholder_image(64, 40, ["x"]).shape == (40, 64, 3)
