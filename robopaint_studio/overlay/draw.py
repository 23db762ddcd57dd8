"""Drawing world-space things onto camera images: points, segments, skeletons, axes, mesh outlines, a force colormap.

Pure, batched functions over arrays. The ``draw_*`` functions take a :class:`~robopaint_studio.camera.Camera`
(OpenCV model, the same one :func:`robopaint_studio.geometry.project_points` uses), world points in metres
and the image they draw on, (H, W, 3) uint8 RGB, which they modify in place and return. ``scale`` maps the
calibration's pixels to the image's (a thumbnail decoded at a quarter of the width has ``scale=0.25``).
:func:`stamp_points` and :func:`draw_projected_segments` are the same drawing on pixels already projected.
Colours are RGB tuples in 0..255.

Points are stamped as small discs with one fancy-indexed assignment and segments drawn with one
``cv2.polylines`` call: a per-point ``cv2.circle`` costs tens of microseconds a point, and a frame has ~4000
taxels per camera.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from ..camera import Camera

__all__ = [
    "AXIS_COLORS",
    "Color",
    "colormap_legend",
    "draw_axes",
    "draw_mesh_outline",
    "draw_points",
    "draw_projected_segments",
    "draw_segments",
    "draw_skeleton",
    "force_colors",
    "stamp_points",
]

Color = tuple[int, int, int]

#: Colours of a frame's x, y, z axes (red, green, blue).
AXIS_COLORS: tuple[Color, Color, Color] = ((230, 40, 40), (40, 200, 40), (40, 90, 240))


# ---------------------------------------------------------------------------------------------------------------
# Colours


@lru_cache(maxsize=8)
def _force_lut(colormap: int) -> np.ndarray:
    """(256, 3) uint8 RGB table of an OpenCV colormap (read-only; built once per colormap)."""
    lut = np.ascontiguousarray(cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], colormap)[:, 0, ::-1])
    lut.setflags(write=False)  # BGR -> RGB above
    return lut


def force_colors(values: np.ndarray, *, vmax: float, colormap: int = cv2.COLORMAP_TURBO) -> np.ndarray:
    """(N,) forces -> (N, 3) uint8 RGB through a perceptual colormap over [0, vmax] (values clipped, NaN = 0)."""
    v = np.clip(np.nan_to_num(np.asarray(values, dtype=np.float64)) / max(vmax, 1e-12), 0.0, 1.0)
    return _force_lut(colormap)[np.round(v * 255).astype(np.intp)]


def colormap_legend(*, height: int, width: int = 16, vmax: float, colormap: int = cv2.COLORMAP_TURBO) -> np.ndarray:
    """(height, width, 3) RGB colour bar for :func:`force_colors`, 0 at the bottom and ``vmax`` at the top."""
    column = force_colors(np.linspace(vmax, 0.0, height), vmax=vmax, colormap=colormap)
    return np.repeat(column[:, None, :], width, axis=1)


# ---------------------------------------------------------------------------------------------------------------
# Pixel-space primitives


def _visible(uv: np.ndarray, depth: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """(N,) bool: in front of the camera, finite, within one image size of the canvas (int32-safe)."""
    h, w = shape[:2]
    u, v = uv[:, 0], uv[:, 1]
    return (depth > 0) & np.isfinite(uv).all(axis=1) & (u > -w) & (u < 2 * w) & (v > -h) & (v < 2 * h)


@lru_cache(maxsize=16)
def _disc(radius: int) -> np.ndarray:
    """(S, 2) integer (dx, dy) offsets of a disc stamp."""
    r = max(0, int(radius))
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    keep = dx * dx + dy * dy <= r * r + r  # a round-ish stamp (r=1: a plus, r=2: a filled disc)
    return np.stack([dx[keep], dy[keep]], axis=1)


def stamp_points(image: np.ndarray, uv: np.ndarray, colors: np.ndarray | Color, *, radius: int) -> np.ndarray:
    """Stamp discs of ``radius`` px at (N, 2) finite pixel positions; ``colors`` one RGB or (N, 3). Later points
    win where discs overlap (pass them sorted by importance). Modifies and returns ``image``."""
    if len(uv) == 0:
        return image
    h, w = image.shape[:2]
    c = np.round(uv).astype(np.int64)
    offs = _disc(radius)
    px = c[:, None, 0] + offs[None, :, 0]
    py = c[:, None, 1] + offs[None, :, 1]
    ok = (px >= 0) & (px < w) & (py >= 0) & (py < h)
    cols = np.broadcast_to(np.asarray(colors, dtype=np.uint8).reshape(-1, 1, 3), (len(c), len(offs), 3))
    image[py[ok], px[ok]] = cols[ok]
    return image


def draw_projected_segments(
    image: np.ndarray, uv_a: np.ndarray, uv_b: np.ndarray, color: Color, *, thickness: int
) -> np.ndarray:
    """Lines between (N, 2) pixel pairs in one ``cv2.polylines`` call (pass only drawable, finite pairs)."""
    if len(uv_a) == 0:
        return image
    lines = np.round(np.stack([uv_a, uv_b], axis=1)).astype(np.int32)
    cv2.polylines(image, list(lines), False, color, thickness, cv2.LINE_AA)
    return image


# ---------------------------------------------------------------------------------------------------------------
# World-space drawing


def draw_points(
    image: np.ndarray,
    camera: Camera,
    points_world: np.ndarray,
    colors: np.ndarray | Color,
    *,
    radius: int = 2,
    scale: float = 1.0,
) -> np.ndarray:
    """Filled dots of ``radius`` px at (N, 3) world points; ``colors`` one RGB or (N, 3) (later points on top)."""
    uv, depth = camera.project(points_world, scale=scale)
    ok = _visible(uv, depth, image.shape)
    cols = np.asarray(colors, dtype=np.uint8).reshape(-1, 3)
    return stamp_points(image, uv[ok], cols if len(cols) == 1 else cols[ok], radius=radius)


def draw_segments(
    image: np.ndarray,
    camera: Camera,
    starts_world: np.ndarray,
    ends_world: np.ndarray,
    color: Color,
    *,
    thickness: int = 2,
    scale: float = 1.0,
) -> np.ndarray:
    """Straight lines between (N, 3) pairs of world points (segments with an end behind the camera are skipped)."""
    n = len(starts_world)
    if n == 0:
        return image
    uv, depth = camera.project(np.concatenate([starts_world, ends_world]), scale=scale)
    ok = _visible(uv[:n], depth[:n], image.shape) & _visible(uv[n:], depth[n:], image.shape)
    return draw_projected_segments(image, uv[:n][ok], uv[n:][ok], color, thickness=thickness)


def draw_skeleton(
    image: np.ndarray,
    camera: Camera,
    joints_world: np.ndarray,
    edges: np.ndarray,
    color: Color,
    *,
    thickness: int = 2,
    scale: float = 1.0,
) -> np.ndarray:
    """A kinematic tree: a line per (E, 2) ``(parent, child)`` index pair into (J, 3) world joint positions, and a
    dot of ``thickness`` px radius at every joint of a drawn edge."""
    uv, depth = camera.project(joints_world, scale=scale)
    ok = _visible(uv, depth, image.shape)
    e = np.asarray(edges, dtype=np.intp).reshape(-1, 2)
    e = e[ok[e].all(axis=1)]
    draw_projected_segments(image, uv[e[:, 0]], uv[e[:, 1]], color, thickness=thickness)
    return stamp_points(image, uv[np.unique(e)], color, radius=thickness)


def draw_axes(
    image: np.ndarray,
    camera: Camera,
    T_world_frames: np.ndarray,
    *,
    length: float | np.ndarray = 0.05,
    thickness: int = 2,
    scale: float = 1.0,
) -> np.ndarray:
    """The x / y / z axes (:data:`AXIS_COLORS`) of one (4, 4) or several (n, 4, 4) frames, ``length`` metres long
    (one value or (n,)), projected in one call."""
    T = np.asarray(T_world_frames, dtype=np.float64).reshape(-1, 4, 4)
    n = len(T)
    if n == 0:
        return image
    lengths = np.broadcast_to(np.asarray(length, dtype=np.float64), (n,))
    tips = T[:, None, :3, 3] + np.swapaxes(T[:, :3, :3], 1, 2) * lengths[:, None, None]  # (n, axis, 3)
    uv, depth = camera.project(np.concatenate([T[:, :3, 3], tips.reshape(-1, 3)]), scale=scale)
    ok = _visible(uv, depth, image.shape)
    for axis, color in enumerate(AXIS_COLORS):
        tip = n + 3 * np.arange(n) + axis
        k = ok[:n] & ok[tip]
        draw_projected_segments(image, uv[:n][k], uv[tip][k], color, thickness=thickness)
    return image


def draw_mesh_outline(
    image: np.ndarray,
    camera: Camera,
    vertices_world: np.ndarray,
    faces: np.ndarray,
    color: Color,
    *,
    thickness: int = 2,
    scale: float = 1.0,
    front_faces_only: bool = False,
) -> np.ndarray:
    """The silhouette of a triangle mesh, (V, 3) world vertices and (F, 3) faces: its projected triangles filled
    into a mask, then the mask's contour. ``front_faces_only``: fill only the triangles facing the camera (by
    projected winding; right for closed, outward-wound meshes, whose front faces alone cover the silhouette)."""
    uv, depth = camera.project(vertices_world, scale=scale)
    tri = uv[faces]  # (F, 3, 2)
    ok = (depth[faces] > 0).all(axis=1) & np.isfinite(tri).all(axis=(1, 2))
    if front_faces_only:
        a, b = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        ok &= a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] > 0  # clockwise on screen (y down) = facing the camera
    if not ok.any():
        return image
    mask = np.zeros(image.shape[:2], np.uint8)
    cv2.fillPoly(mask, list(np.round(tri[ok]).astype(np.int32)), 255)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(image, contours, -1, color, thickness, cv2.LINE_AA)
    return image
