"""A camera image with the frame's overlays: glove, object, retargeted DexH13, taxel forces, correspondences.

:func:`compose_camera_view` draws a :class:`~robopaint_studio.overlay.frame_geometry.FrameGeometry` onto one
decoded (possibly downscaled) image with the camera's real calibration (OpenCV model, distortion included);
:func:`render_camera_thumbnail` picks the video frame aligned to an observation frame, decodes it at a
maximum width and composes it, or returns a placeholder for a camera without video. Images are (H, W, 3)
uint8 RGB; colours RGB 0..255; forces in newtons.

The drawing primitives (batched: one disc stamp or ``cv2.polylines`` call per overlay) are
:mod:`robopaint_studio.overlay.draw`'s; this module picks what to draw, its colours and sizes.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import lru_cache
from typing import TYPE_CHECKING

import cv2
import numpy as np

from ..camera import Camera
from .draw import (
    Color,
    colormap_legend,
    draw_axes,
    draw_mesh_outline,
    draw_points,
    draw_segments,
    draw_skeleton,
    force_colors,
)
from .frame_geometry import FrameGeometry, HandGeometry

if TYPE_CHECKING:
    from ..episode import CameraStream, Episode

__all__ = [
    "OverlayLayers",
    "aligned_video_frame",
    "compose_camera_view",
    "placeholder_image",
    "render_camera_thumbnail",
    "thumbnail_size",
]

GLOVE_COLORS: dict[str, Color] = {"right": (255, 215, 0), "left": (0, 215, 255)}
DEX_COLORS: dict[str, Color] = {"right": (255, 70, 200), "left": (170, 110, 255)}
OBJECT_COLOR: Color = (60, 255, 110)
CORRESPONDENCE_COLOR: Color = (255, 255, 255)
PAD_FORCE_COLOR: Color = (255, 60, 40)


@dataclass(frozen=True)
class OverlayLayers:
    """Which overlays :func:`compose_camera_view` draws (one toggle per overlay)."""

    glove_outline: bool = True
    glove_skeleton: bool = True
    glove_taxels: bool = True
    object_outline: bool = True
    dex_outline: bool = False
    dex_skeleton: bool = True
    dex_taxels: bool = True
    correspondence: bool = False
    pad_forces: bool = False
    wrist_axes: bool = True
    force_legend: bool = True
    caption: bool = False

    @classmethod
    def none(cls) -> OverlayLayers:
        """Every overlay off (the bare image)."""
        return cls(**{f.name: False for f in fields(cls)})

    @classmethod
    def only(cls, *names: str) -> OverlayLayers:
        """Only the named overlays on, e.g. ``OverlayLayers.only("wrist_axes")``."""
        unknown = set(names) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"unknown overlay layers {sorted(unknown)}")
        return cls(**{f.name: f.name in names for f in fields(cls)})


# ---------------------------------------------------------------------------------------------------------------
# Overlay pieces (the drawing itself is :mod:`.draw`'s)


@lru_cache(maxsize=16)
def _legend_bar(height: int, width: int, vmax: float) -> np.ndarray:
    bar = colormap_legend(height=height, width=width, vmax=vmax)
    bar.setflags(write=False)
    return bar


def _hand(
    image: np.ndarray,
    view: Camera,
    hand: HandGeometry,
    color: Color,
    *,
    outline: bool,
    skeleton: bool,
    thickness: int,
    scale: float,
) -> None:
    """A hand's link-box silhouette and / or kinematic tree (the boxes are closed and wound outward)."""
    if outline:
        verts, faces = hand.box_mesh()
        draw_mesh_outline(image, view, verts, faces, color, thickness=thickness, scale=scale, front_faces_only=True)
    if skeleton:
        draw_skeleton(image, view, hand.link_positions, hand.edges, color, thickness=thickness, scale=scale)


def _taxels(
    image: np.ndarray,
    view: Camera,
    hand: HandGeometry,
    *,
    force_max: float,
    min_force: float,
    radius: int,
    scale: float,
) -> None:
    sel = np.flatnonzero(hand.taxel_forces >= min_force) if min_force > 0 else np.arange(len(hand.taxels))
    if sel.size == 0:
        return
    sel = sel[np.argsort(hand.taxel_forces[sel], kind="stable")]  # strongest contacts drawn last (on top)
    colors = force_colors(hand.taxel_forces[sel], vmax=force_max)
    draw_points(image, view, hand.taxels[sel], colors, radius=radius, scale=scale)


def _legend(image: np.ndarray, *, force_max: float) -> None:
    h, w = image.shape[:2]
    bar_h = max(16, int(0.4 * h))
    bar_w = max(6, w // 60)
    x0, y0 = w - bar_w - max(4, w // 80), max(12, h // 20)
    if x0 < 0 or y0 + bar_h > h:
        return
    image[y0 : y0 + bar_h, x0 : x0 + bar_w] = _legend_bar(bar_h, bar_w, float(force_max))
    cv2.rectangle(image, (x0 - 1, y0 - 1), (x0 + bar_w, y0 + bar_h), (255, 255, 255), 1)
    font_scale = max(0.3, w / 1600)
    for text, y in ((f"{force_max:g} N", y0 - 3), ("0", y0 + bar_h + int(12 * font_scale / 0.4))):
        (tw, _), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, font_scale, 1)
        org = (max(0, min(x0 + bar_w - tw, w - tw)), min(max(y, 8), h - 2))
        _text(image, text, org, font_scale)


def _text(image: np.ndarray, text: str, org: tuple[int, int], font_scale: float) -> None:
    """White text on a dark box (readable on any background); ``org`` is the baseline's left end."""
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, font_scale, 1)
    x, y = org
    cv2.rectangle(image, (x - 2, y - th - 2), (x + tw + 2, y + base), (20, 20, 20), -1)
    cv2.putText(image, text, org, cv2.FONT_HERSHEY_SIMPLEX, font_scale, (255, 255, 255), 1, cv2.LINE_AA)


# ---------------------------------------------------------------------------------------------------------------


def compose_camera_view(
    image: np.ndarray,
    camera: Camera,
    geometry: FrameGeometry | None,
    *,
    layers: OverlayLayers = OverlayLayers(),
    scale: float | None = None,
    force_max: float = 1.0,
    taxel_min_force: float = 0.02,
    force_arrow_scale: float = 0.003,
    caption: str | None = None,
) -> np.ndarray:
    """The overlays of ``geometry`` drawn onto a copy of ``image`` (H, W, 3) uint8 RGB (the input is untouched).

    ``camera``: the camera the image was seen from (at its calibration size); ``scale``: image pixels per
    calibration pixel (None: ``W / camera.width``, right for a thumbnail decoded with the aspect kept).
    ``force_max``: the force (N) at the top of the taxel colormap; ``taxel_min_force``: taxels below this
    force are not drawn (default 0.02 N: the contacts only; 0: every taxel). ``force_arrow_scale``: metres of
    pad-force segment per newton (from the pad centre along its outward normal). ``caption``: text drawn at the
    top left when ``layers.caption``.
    """
    out = np.array(image, dtype=np.uint8, copy=True)
    if out.ndim != 3 or out.shape[2] != 3:
        raise ValueError(f"image must be (H, W, 3) RGB, got shape {out.shape}")
    h, w = out.shape[:2]
    s = float(w / camera.width if scale is None else scale)
    th = max(1, round(w / 400))
    radius = max(1, round(w / 500))
    if geometry is not None:
        if layers.object_outline:
            for obj in geometry.objects:
                verts = obj.vertices_world()
                if verts is not None and obj.mesh is not None:
                    draw_mesh_outline(out, camera, verts, obj.mesh.faces, OBJECT_COLOR, thickness=th, scale=s)
        for side, glove in geometry.gloves.items():
            color = GLOVE_COLORS.get(side, (255, 255, 255))
            _hand(out, camera, glove, color, outline=layers.glove_outline, skeleton=layers.glove_skeleton,
                  thickness=th, scale=s)  # fmt: skip
        for side, dex in geometry.dexh13.items():
            color = DEX_COLORS.get(side, (255, 0, 255))
            _hand(out, camera, dex, color, outline=layers.dex_outline, skeleton=layers.dex_skeleton,
                  thickness=th, scale=s)  # fmt: skip
        if layers.correspondence:
            for lines in geometry.correspondences.values():
                draw_segments(out, camera, lines.starts, lines.ends, CORRESPONDENCE_COLOR, thickness=1, scale=s)
        for hand, on in [(g, layers.glove_taxels) for g in geometry.gloves.values()] + [
            (d, layers.dex_taxels) for d in geometry.dexh13.values()
        ]:
            if on:
                _taxels(out, camera, hand, force_max=force_max, min_force=taxel_min_force, radius=radius,
                        scale=s)  # fmt: skip
        if layers.pad_forces:
            for hand in geometry.hands():
                k = hand.pad_force > 1e-3
                tips = hand.pad_center[k] + hand.pad_normal[k] * (force_arrow_scale * hand.pad_force[k])[:, None]
                draw_segments(out, camera, hand.pad_center[k], tips, PAD_FORCE_COLOR, thickness=th, scale=s)
        if layers.wrist_axes:
            hands = geometry.hands()
            lengths = np.array([0.05 if hand.kind == "glove" else 0.035 for hand in hands])
            frames = np.array([hand.T_world_wrist for hand in hands]).reshape(-1, 4, 4)
            draw_axes(out, camera, frames, length=lengths, thickness=th, scale=s)
    if layers.force_legend and geometry is not None and (layers.glove_taxels or layers.dex_taxels):
        _legend(out, force_max=force_max)
    if layers.caption and caption:
        _text(out, caption, (max(3, w // 100), max(12, h // 16)), max(0.35, w / 1400))
    return out


# ---------------------------------------------------------------------------------------------------------------
# Thumbnails


def thumbnail_size(width: int, height: int, *, max_width: int | None) -> tuple[int, int]:
    """(w, h) of a ``width`` x ``height`` picture shrunk to at most ``max_width`` wide, aspect kept (as
    :meth:`VideoStream.frame` does)."""
    if max_width is None or max_width >= width:
        return int(width), int(height)
    w = max(2, int(max_width))
    return w, max(2, round(height * w / width))


def placeholder_image(width: int, height: int, lines: list[str] | tuple[str, ...]) -> np.ndarray:
    """(height, width, 3) uint8: a dark grey card with a crossed frame and ``lines`` of text, centred."""
    img = np.full((max(2, height), max(2, width), 3), 48, np.uint8)
    h, w = img.shape[:2]
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), (110, 110, 110), 1)
    cv2.line(img, (0, 0), (w - 1, h - 1), (70, 70, 70), 1, cv2.LINE_AA)
    cv2.line(img, (0, h - 1), (w - 1, 0), (70, 70, 70), 1, cv2.LINE_AA)
    font_scale = max(0.3, min(1.0, w / 900))
    sizes = [cv2.getTextSize(t, cv2.FONT_HERSHEY_SIMPLEX, font_scale, 1)[0] for t in lines]
    line_h = int(max([s[1] for s in sizes], default=10) * 1.8)
    y = h // 2 - (len(lines) - 1) * line_h // 2
    for text, (tw, th) in zip(lines, sizes, strict=True):
        _text(img, text, (max(2, (w - tw) // 2), y + th // 2), font_scale)
        y += line_h
    return img


def aligned_video_frame(camera: CameraStream, frame: int) -> int:
    """The camera's own frame nearest in time to observation frame ``frame`` (the reader's alignment)."""
    return int(camera.alignment().frame[frame])


def _resolve_camera(
    episode: Episode, camera: str | CameraStream
) -> tuple[CameraStream | None, str, str | None]:
    """(camera or None, display name, why there is no picture or None)."""
    if not isinstance(camera, str):
        return camera, camera.name, None if camera.has_video else _no_video_reason(episode, camera.group)
    try:
        cam = episode.camera(camera)
    except KeyError:
        group = camera.removesuffix("/depth")
        if camera.endswith("/depth") and any(c.name == group and c.aligned_depth for c in episode.layout.cameras):
            return None, camera, "depth only (aligned_depth)"
        raise
    return cam, cam.name, None if cam.has_video else _no_video_reason(episode, cam.group)


def _no_video_reason(episode: Episode, group: str) -> str:
    depth = any(c.name == group and c.aligned_depth for c in episode.layout.cameras)
    return "no video stream (depth only)" if depth else "no video stream in this file"


def render_camera_thumbnail(
    episode: Episode,
    camera: str | CameraStream,
    frame: int,
    geometry: FrameGeometry | None,
    *,
    max_width: int = 640,
    layers: OverlayLayers = OverlayLayers(),
    proxy: bool = False,
    force_max: float = 1.0,
    taxel_min_force: float = 0.02,
    view: Camera | None = None,
) -> np.ndarray:
    """Observation frame ``frame`` of ``camera`` (a name such as ``RGB_Camera0`` / ``RGBD_0/color``, or a
    :class:`~robopaint_studio.episode.CameraStream`) as (h, w, 3) uint8 RGB at most ``max_width`` wide, with
    ``geometry``'s overlays (None: the bare frame). The video frame is the one the reader's clock alignment pairs
    with ``frame``.

    ``proxy``: open the stream with its MJPEG proxy (fast random access once built; see
    :meth:`Episode.video`). A camera without video (e.g. ``RGBD_0/depth``, or a stream missing from the
    file) or a frame that cannot be decoded gives a placeholder card with the reason, never an exception;
    an unknown camera name raises ``KeyError``. ``view``: the calibration to draw with (e.g. a corrected pose;
    default: the stream's :meth:`~robopaint_studio.episode.CameraStream.camera`).
    """
    from ..episode.errors import EpisodeError
    from ..video.errors import VideoError

    cam, name, reason = _resolve_camera(episode, camera)
    if cam is None or reason is not None:
        if cam is not None:
            w, h = thumbnail_size(cam.width, cam.height, max_width=max_width)
        else:
            group = next((c for c in episode.cameras if c.group == name.removesuffix("/depth")), None)
            w, h = thumbnail_size(group.width if group else 16, group.height if group else 10, max_width=max_width)
        return placeholder_image(w, h, [name, reason or "no picture"])
    try:
        k = aligned_video_frame(cam, frame)
        video = cam.video(proxy=proxy)
        image = video.frame(min(k, video.num_frames - 1), max_width=max_width)
    except (VideoError, EpisodeError, ValueError) as exc:
        w, h = thumbnail_size(cam.width, cam.height, max_width=max_width)
        return placeholder_image(w, h, [name, "cannot decode this frame", str(exc)[-60:]])
    caption = f"{name}  #{frame}  ({k})"
    return compose_camera_view(
        image,
        cam.camera() if view is None else view,
        geometry,
        layers=layers,
        scale=image.shape[1] / (cam.width if view is None else view.width),
        force_max=force_max,
        taxel_min_force=taxel_min_force,
        caption=caption,
    )
