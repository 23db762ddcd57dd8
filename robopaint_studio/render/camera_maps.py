"""A calibration's pinhole canvas and distortion remap tables, for rendering through its exact camera model.

A camera is rendered as an ideal pinhole with the same focal lengths on a canvas a little larger than the image,
then warped with ``cv2.remap`` into the distorted image: each output pixel holds the undistorted (pinhole)
pixel that OpenCV's distortion model sends there (see :mod:`.camera`).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..camera import Camera

__all__ = ["CameraMaps", "IntrinsicsKey"]

#: Hashable identity of a calibration's intrinsics: (width, height, K bytes, dist bytes).
IntrinsicsKey = tuple[int, int, bytes, bytes]


class CameraMaps:
    """Canvas size, pinhole render intrinsics and (lazily built) distortion remap tables of one calibration.

    ``canvas``: (Wc, Hc) pixels of the ideal pinhole render; ``K_render``: its (3, 3) intrinsics (``K`` with the
    principal point shifted by the canvas margin). :meth:`maps` gives, per output pixel, the canvas pixel
    that OpenCV's distortion model maps onto it.
    """

    _CRIT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 60, 1e-10)

    def __init__(self, K: np.ndarray, dist: np.ndarray | None, width: int, height: int) -> None:
        W, H = int(width), int(height)
        self._K = np.asarray(K, dtype=np.float64)
        self._dist = np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64).ravel()
        self._size = (W, H)
        # The canvas must contain the undistorted image of the output's border (cheap: border pixels only).
        u = np.arange(W, dtype=np.float64)
        v = np.arange(H, dtype=np.float64)
        border = np.concatenate(
            [
                np.stack([u, np.zeros(W)], 1),
                np.stack([u, np.full(W, H - 1.0)], 1),
                np.stack([np.zeros(H), v], 1),
                np.stack([np.full(H, W - 1.0), v], 1),
            ]
        )
        und = self._undistort(border)
        lo = np.floor(und.min(axis=0)).astype(int)
        hi = np.ceil(und.max(axis=0)).astype(int)
        self._mx = int(max(0, -lo[0], hi[0] - (W - 1))) + 2
        self._my = int(max(0, -lo[1], hi[1] - (H - 1))) + 2
        self.canvas = (W + 2 * self._mx, H + 2 * self._my)
        self.K_render = self._K.copy()
        self.K_render[0, 2] += self._mx
        self.K_render[1, 2] += self._my
        self._maps: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    @classmethod
    def for_camera(cls, camera: Camera) -> CameraMaps:
        return cls(camera.K, camera.dist, camera.width, camera.height)

    @staticmethod
    def key(camera: Camera) -> IntrinsicsKey:
        """Hashable identity of a calibration's intrinsics (pose excluded)."""
        return (camera.width, camera.height, camera.K.tobytes(), camera.dist.tobytes())

    def _undistort(self, pts: np.ndarray) -> np.ndarray:
        return cv2.undistortPoints(pts.reshape(-1, 1, 2), self._K, self._dist, None, None, self._K, self._CRIT).reshape(
            -1, 2
        )

    def maps(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(map1, map2) fixed-point maps for colour, (mapx, mapy) (H, W) float32 canvas pixels for depth/ids."""
        if self._maps is None:
            W, H = self._size
            u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
            und = self._undistort(np.stack([u.ravel(), v.ravel()], axis=1)).reshape(H, W, 2)
            mapx = (und[..., 0] + self._mx).astype(np.float32)
            mapy = (und[..., 1] + self._my).astype(np.float32)
            map1, map2 = cv2.convertMaps(mapx, mapy, cv2.CV_16SC2)
            self._maps = (map1, map2, mapx, mapy)
        return self._maps
