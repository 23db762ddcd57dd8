"""Drawing world-space things onto camera images: points, skeletons, axes, mesh outlines, a force colormap.

Pure functions over arrays. Every function takes the camera as ``(T_world_cam, K, dist)`` (OpenCV model, the
same one :func:`robopaint_studio.geometry.project_points` uses) plus the image it draws on (H, W, 3) uint8 RGB,
which it modifies in place and returns. ``scale`` maps the calibration's pixels to the image's (a thumbnail
decoded at a quarter of the width has ``scale=0.25``). Colours are RGB tuples in 0..255.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from ..geometry import project_points

Color = tuple[int, int, int]


@dataclass(frozen=True)
class CameraView:
    """A camera's calibration, as the drawing functions need it (``T_world_cam`` maps camera to world)."""

    T_world_cam: np.ndarray
    K: np.ndarray
    dist: np.ndarray
    width: int
    height: int

    def project(self, points_world: np.ndarray, *, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) pixel coordinates in an image ``scale`` times the calibration size, and (N,) depth in metres."""
        uv, depth = project_points(points_world, T_world_cam=self.T_world_cam, K=self.K, dist=self.dist)
        return uv * scale, depth


def force_colors(values: np.ndarray, *, vmax: float, colormap: int = cv2.COLORMAP_TURBO) -> np.ndarray:
    """(N,) forces -> (N, 3) uint8 RGB through a perceptual colormap over [0, vmax] (values clipped)."""
    v = np.clip(np.nan_to_num(np.asarray(values, dtype=np.float64)) / max(vmax, 1e-12), 0.0, 1.0)
    lut = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], colormap)[:, 0, ::-1]  # BGR -> RGB
    return lut[np.round(v * 255).astype(int)]


def colormap_legend(*, height: int, width: int = 16, vmax: float, colormap: int = cv2.COLORMAP_TURBO) -> np.ndarray:
    """(height, width, 3) RGB colour bar for :func:`force_colors`, 0 at the bottom and ``vmax`` at the top."""
    column = force_colors(np.linspace(vmax, 0.0, height), vmax=vmax, colormap=colormap)
    return np.repeat(column[:, None, :], width, axis=1).astype(np.uint8)


def _visible(uv: np.ndarray, depth: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    h, w = shape[:2]
    return (depth > 0) & np.isfinite(uv).all(axis=1) & (uv[:, 0] > -w) & (uv[:, 0] < 2 * w) & (uv[:, 1] > -h) & (
        uv[:, 1] < 2 * h
    )


def draw_points(
    image: np.ndarray,
    camera: CameraView,
    points_world: np.ndarray,
    colors: np.ndarray | Color,
    *,
    radius: int = 2,
    scale: float = 1.0,
) -> np.ndarray:
    """Filled dots at (N, 3) world points; ``colors`` one RGB or (N, 3)."""
    uv, depth = camera.project(points_world, scale=scale)
    ok = _visible(uv, depth, image.shape)
    cols = np.broadcast_to(np.asarray(colors, dtype=np.int64).reshape(-1, 3), (len(uv), 3))
    for (u, v), c in zip(uv[ok], cols[ok], strict=True):
        cv2.circle(image, (int(round(u)), int(round(v))), radius, tuple(int(x) for x in c), -1, cv2.LINE_AA)
    return image


def draw_segments(
    image: np.ndarray,
    camera: CameraView,
    starts_world: np.ndarray,
    ends_world: np.ndarray,
    color: Color,
    *,
    thickness: int = 2,
    scale: float = 1.0,
) -> np.ndarray:
    """Straight lines between (N, 3) pairs of world points (segments with an end behind the camera are skipped)."""
    uv, depth = camera.project(np.concatenate([starts_world, ends_world]), scale=scale)
    n = len(starts_world)
    ok = _visible(uv[:n], depth[:n], image.shape) & _visible(uv[n:], depth[n:], image.shape)
    for a, b in zip(uv[:n][ok], uv[n:][ok], strict=True):
        cv2.line(image, (int(round(a[0])), int(round(a[1]))), (int(round(b[0])), int(round(b[1]))), color, thickness,
                 cv2.LINE_AA)
    return image


def draw_skeleton(
    image: np.ndarray,
    camera: CameraView,
    link_positions_world: dict[str, np.ndarray],
    edges: Sequence[tuple[str, str]],
    color: Color,
    *,
    thickness: int = 2,
    scale: float = 1.0,
) -> np.ndarray:
    """A kinematic tree: a line per ``(parent, child)`` edge between link origins, dots at the joints."""
    pairs = [(link_positions_world[a], link_positions_world[b]) for a, b in edges
             if a in link_positions_world and b in link_positions_world]
    if not pairs:
        return image
    starts, ends = (np.array(x) for x in zip(*pairs, strict=True))
    draw_segments(image, camera, starts, ends, color, thickness=thickness, scale=scale)
    return draw_points(image, camera, ends, color, radius=thickness + 1, scale=scale)


def draw_axes(
    image: np.ndarray, camera: CameraView, T_world_frame: np.ndarray, *, length: float = 0.05, thickness: int = 2,
    scale: float = 1.0,
) -> np.ndarray:
    """A frame's x (red), y (green), z (blue) axes, ``length`` metres long."""
    origin = T_world_frame[:3, 3]
    for axis, color in enumerate(((230, 40, 40), (40, 200, 40), (40, 90, 240))):
        tip = origin + length * T_world_frame[:3, axis]
        draw_segments(image, camera, origin[None], tip[None], color, thickness=thickness, scale=scale)
    return image


def draw_mesh_outline(
    image: np.ndarray,
    camera: CameraView,
    vertices_world: np.ndarray,
    faces: np.ndarray,
    color: Color,
    *,
    thickness: int = 2,
    scale: float = 1.0,
) -> np.ndarray:
    """The silhouette of a triangle mesh: its projected triangles filled into a mask, then the mask's contour."""
    uv, depth = camera.project(vertices_world, scale=scale)
    tri_ok = (depth[faces] > 0).all(axis=1) & np.isfinite(uv[faces]).all(axis=(1, 2))
    if not tri_ok.any():
        return image
    mask = np.zeros(image.shape[:2], np.uint8)
    pts = np.round(uv[faces[tri_ok]]).astype(np.int32)
    cv2.fillPoly(mask, list(pts), 255)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(image, contours, -1, color, thickness, cv2.LINE_AA)
    return image
