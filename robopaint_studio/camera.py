"""The one camera type: a calibrated pinhole camera (OpenCV model) posed in the DF-2 world.

Every stage that draws, renders, paints, exports or shows a camera takes a :class:`Camera`: an episode's
streams give theirs (:meth:`robopaint_studio.episode.reader.CameraStream.camera`, under the episode's
extrinsics convention), the sidecar's virtual views hold one, the renderer, the overlays and the GUI draw
with one.

Frames and units: ``T_world_cam`` (4, 4) maps camera coordinates (OpenCV optical frame: x right, y down,
z forward) to the DF-2 world, metres; ``K`` (3, 3) pixels, pixel centres at integers; ``dist`` OpenCV
distortion coefficients (4, 5, 8, 12 or 14; zeros: none); ``width`` x ``height`` pixels (the calibration
size). Arrays are private float64 copies, read-only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .geometry import project_points

__all__ = ["Camera", "CameraKind"]

#: ``rgb``: an RGB camera of the episode; ``rgbd``: a stream (colour or stereo eye) of an RGB-D camera;
#: ``virtual``: a view that is not in the episode (the sidecar's virtual views, a synthetic rig).
CameraKind = Literal["rgb", "rgbd", "virtual"]


def _frozen(value: np.ndarray, shape: tuple[int, ...] | None, what: str) -> np.ndarray:
    array = np.array(value, dtype=np.float64)  # a private copy
    if shape is not None:
        if array.size != int(np.prod(shape)):
            raise ValueError(f"camera {what} must be {'x'.join(map(str, shape))}, got shape {array.shape}")
        array = array.reshape(shape)
    else:
        array = array.ravel()
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False, kw_only=True)
class Camera:
    """A calibrated camera (see the module docstring for frames and units). ``edited``: its pose is a
    person's override (the sidecar's), not the file's calibration. Compared by identity."""

    name: str
    kind: CameraKind
    K: np.ndarray
    dist: np.ndarray
    width: int
    height: int
    T_world_cam: np.ndarray
    edited: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", _frozen(self.K, (3, 3), "K"))
        object.__setattr__(self, "dist", _frozen(self.dist, None, "dist"))
        object.__setattr__(self, "T_world_cam", _frozen(self.T_world_cam, (4, 4), "T_world_cam"))
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @property
    def is_virtual(self) -> bool:
        """Not a camera of the episode: nothing was filmed from it (it is painted over the static scene)."""
        return self.kind == "virtual"

    @property
    def has_distortion(self) -> bool:
        """Any non-zero distortion coefficient."""
        return bool(np.any(self.dist != 0.0))

    def project(self, points_world: np.ndarray, *, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) pixel coordinates of (N, 3) world points in an image ``scale`` times the calibration size
        (NaN behind the camera) and their (N,) camera-frame z in metres."""
        uv, depth = project_points(points_world, T_world_cam=self.T_world_cam, K=self.K, dist=self.dist)
        return (uv * scale if scale != 1.0 else uv), depth

    def with_pose(self, T_world_cam: np.ndarray, *, edited: bool = True) -> Camera:
        """This camera moved to ``T_world_cam`` (a person's override unless ``edited=False``)."""
        return dataclasses.replace(self, T_world_cam=T_world_cam, edited=edited)

    def scaled(self, max_width: int | None) -> Camera:
        """This camera at most ``max_width`` pixels wide (``K`` scaled with the image, aspect kept); itself
        when it is no wider (or ``max_width`` is None)."""
        if max_width is None or self.width <= max_width:
            return self
        s = max_width / self.width
        K = self.K.copy()
        K[:2] *= s
        return dataclasses.replace(self, K=K, width=int(max_width), height=max(2, round(self.height * s)))
