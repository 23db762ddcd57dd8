"""Points seen by two or more calibrated cameras, triangulated to the world: :func:`triangulate_point` and, for
ArUco markers, :func:`triangulate_markers`.

Each camera's pixels are undistorted with its own K and distortion into normalised coordinates, then the
point is the linear (DLT) least-squares solution over all views with ``P = [R | t]`` of ``T_cam_world =
inv(T_world_cam)``, refined by a few Gauss-Newton steps on the pixel reprojection error (the DLT minimises an
algebraic error that weights far cameras more). World metres; errors in pixels of each camera's image.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from robopaint_studio.camera import Camera
from robopaint_studio.geometry import invert_transform

from .errors import SplatError
from .markers import MarkerDetection

__all__ = ["TriangulatedMarker", "TriangulatedPoint", "triangulate_markers", "triangulate_point"]

_REFINE_STEPS = 5


@dataclass(frozen=True, eq=False, kw_only=True)
class TriangulatedPoint:
    """One point from several views."""

    #: (3,) world metres
    position: np.ndarray
    #: (V,) distance (px) between each view's observed pixel and the point's projection into it
    reprojection_px: np.ndarray


@dataclass(frozen=True, eq=False, kw_only=True)
class TriangulatedMarker:
    """An ArUco marker's corners from several cameras."""

    marker_id: int
    #: (4, 3) world metres, OpenCV's corner order (see :mod:`.markers`)
    corners_world: np.ndarray
    #: names of the cameras it was seen by
    cameras: tuple[str, ...]
    #: RMS and largest reprojection error (px) over its corners and cameras
    reprojection_rms_px: float
    reprojection_max_px: float


def _normalised(camera: Camera, pixel: np.ndarray) -> np.ndarray:
    pts = np.asarray(pixel, dtype=np.float64).reshape(1, 1, 2)
    return cv2.undistortPoints(pts, np.asarray(camera.K, np.float64), np.asarray(camera.dist, np.float64))[0, 0]


def triangulate_point(*, cameras: Sequence[Camera], pixels: Sequence[np.ndarray]) -> TriangulatedPoint:
    """The world point seen at ``pixels[i]`` ((2,) distorted image px) by ``cameras[i]`` (>= 2 views)."""
    if len(cameras) != len(pixels) or len(cameras) < 2:
        raise SplatError(f"triangulation needs a pixel in each of >= 2 cameras, got {len(cameras)} cameras and "
                         f"{len(pixels)} pixels")  # fmt: skip
    poses = [invert_transform(np.asarray(c.T_world_cam, np.float64))[:3] for c in cameras]
    rows = []
    for P, cam, px in zip(poses, cameras, pixels, strict=True):
        x, y = _normalised(cam, px)
        rows += [x * P[2] - P[0], y * P[2] - P[1]]
    _, _, Vt = np.linalg.svd(np.asarray(rows))
    X = Vt[-1]
    if abs(X[3]) < 1e-12:
        raise SplatError(f"triangulation in {', '.join(c.name for c in cameras)}: the rays are parallel")
    point = X[:3] / X[3]
    observed = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    for _ in range(_REFINE_STEPS):
        residual, jacobian = [], []
        for cam, px in zip(cameras, observed, strict=True):
            uv = cam.project(point[None])[0][0]
            # forward differences of the full (distorted) projection: exact model, 3 extra projections
            J = np.stack([(cam.project((point + d)[None])[0][0] - uv) / 1e-6 for d in np.eye(3) * 1e-6], axis=1)
            residual.append(uv - px)
            jacobian.append(J)
        r, J = np.concatenate(residual), np.concatenate(jacobian)
        if not np.isfinite(r).all():
            break
        point = point - np.linalg.lstsq(J, r, rcond=None)[0]
    errors = np.array([np.linalg.norm(c.project(point[None])[0][0] - px)
                       for c, px in zip(cameras, observed, strict=True)])  # fmt: skip
    return TriangulatedPoint(position=point, reprojection_px=errors)


def triangulate_markers(
    *, detections: Mapping[str, Sequence[MarkerDetection]], cameras: Mapping[str, Camera]
) -> dict[int, TriangulatedMarker]:
    """Each marker id seen in >= 2 of the cameras named by ``detections`` (camera name -> its markers, pixels
    of that camera's calibration size), its 4 corners triangulated; markers seen once are left out."""
    seen: dict[int, list[tuple[str, np.ndarray]]] = {}
    for name, found in detections.items():
        for det in found:
            seen.setdefault(det.marker_id, []).append((name, det.corners_px))
    out: dict[int, TriangulatedMarker] = {}
    for marker_id, views in sorted(seen.items()):
        if len(views) < 2:
            continue
        cams = [cameras[name] for name, _ in views]
        points = [triangulate_point(cameras=cams, pixels=[c[k] for _, c in views]) for k in range(4)]
        errors = np.concatenate([p.reprojection_px for p in points])
        out[marker_id] = TriangulatedMarker(
            marker_id=marker_id, corners_world=np.stack([p.position for p in points]),
            cameras=tuple(name for name, _ in views), reprojection_rms_px=float(np.sqrt(np.mean(errors**2))),
            reprojection_max_px=float(errors.max()),
        )  # fmt: skip
    return out
