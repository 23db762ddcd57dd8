"""Rendering for a camera with lens distortion: render a pinhole image (same focal lengths, a canvas large enough
to hold every undistorted ray of the distorted image), then warp it to the distorted image with OpenCV.

For each pixel centre of the distorted image, ``cv2.undistortPoints`` (iterated to convergence) gives its
undistorted ray; ``K`` of the canvas puts that ray at ``map_x, map_y``; ``cv2.remap`` samples the canvas there
(bilinear for colour and coverage, nearest for depth, whose camera z is the same for the distorted and the pinhole
projection of a point). The maps of the last few lenses are kept.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import cv2
import numpy as np

from robopaint_studio.camera import Camera

from .errors import SplatError

__all__ = ["DistortionWarp", "distortion_warp", "warp_image"]

#: a canvas at most this many times the image size on each side (a wide-angle rational model can send corner
#: rays far out; beyond this the canvas would cost more than the view is worth)
_MAX_CANVAS_FACTOR = 3.0
_CACHE: dict[bytes, DistortionWarp] = {}
_CACHE_SIZE = 8


class DistortionWarp(NamedTuple):
    """The pinhole canvas to render and the maps that warp it onto the distorted camera."""

    #: the camera to render: same pose and focal lengths, no distortion, shifted principal point, larger size
    canvas: Camera
    #: (H, W) float32 canvas x of each distorted pixel centre
    map_x: np.ndarray
    #: (H, W) float32 canvas y of each distorted pixel centre
    map_y: np.ndarray


def _key(camera: Camera) -> bytes:
    return camera.K.tobytes() + camera.dist.tobytes() + np.array([camera.width, camera.height]).tobytes()


def distortion_warp(*, camera: Camera) -> DistortionWarp:
    """The canvas and maps for ``camera`` (which has distortion; see the module docstring)."""
    key = _key(camera)
    cached = _CACHE.get(key)
    if cached is not None:  # the maps depend on the lens only: the canvas takes this camera's pose
        canvas = dataclasses.replace(cached.canvas, T_world_cam=camera.T_world_cam, name=camera.name)
        return cached._replace(canvas=canvas)
    xs, ys = np.meshgrid(np.arange(camera.width, dtype=np.float64), np.arange(camera.height, dtype=np.float64))
    pixels = np.stack([xs.ravel(), ys.ravel()], axis=1).reshape(-1, 1, 2)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)
    # iterated to convergence (the default is 5 fixed iterations: visibly off in the corners)
    rays = cv2.undistortPoints(pixels, camera.K, camera.dist, None, None, camera.K, criteria).reshape(-1, 2)
    if not np.isfinite(rays).all():
        raise SplatError(f"camera {camera.name}: its distortion cannot be inverted over the whole image")
    low = np.floor(rays.min(axis=0)) - 2.0
    high = np.ceil(rays.max(axis=0)) + 2.0
    size = np.array([camera.width, camera.height], dtype=np.float64)
    low = np.maximum(np.minimum(low, 0.0), -(_MAX_CANVAS_FACTOR - 1.0) / 2.0 * size)
    high = np.minimum(np.maximum(high, size - 1.0), size - 1.0 + (_MAX_CANVAS_FACTOR - 1.0) / 2.0 * size)
    K = camera.K.copy()
    K[0, 2] -= low[0]
    K[1, 2] -= low[1]
    canvas = dataclasses.replace(
        camera,
        K=K,
        dist=np.zeros(5),
        width=int(high[0] - low[0]) + 1,
        height=int(high[1] - low[1]) + 1,
    )
    maps = (rays - low).astype(np.float32)
    warp = DistortionWarp(
        canvas=canvas,
        map_x=maps[:, 0].reshape(camera.height, camera.width),
        map_y=maps[:, 1].reshape(camera.height, camera.width),
    )
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = warp
    return warp


def warp_image(
    image: np.ndarray, *, warp: DistortionWarp, nearest: bool, border: float | tuple[float, ...]
) -> np.ndarray:
    """``image`` rendered on ``warp.canvas`` sampled onto the distorted camera."""
    interpolation = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
    value = border if isinstance(border, tuple) else (border,)
    return cv2.remap(image, warp.map_x, warp.map_y, interpolation, borderMode=cv2.BORDER_CONSTANT, borderValue=value)
