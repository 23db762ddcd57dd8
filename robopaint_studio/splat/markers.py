"""ArUco markers found in one image: :func:`detect_markers`, corners to subpixel accuracy.

Corners are image pixel coordinates with pixel centres at integers (OpenCV's and
:func:`robopaint_studio.geometry.project_points`' convention), in OpenCV's order: the marker image's top-left,
top-right, bottom-right, bottom-left. Distortion is not removed here (see :mod:`.triangulate`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .errors import SplatError

__all__ = ["DEFAULT_DICTIONARY", "MarkerDetection", "aruco_dictionary", "detect_markers"]

DEFAULT_DICTIONARY = "4X4_50"
#: cells across a 4x4 marker's black square (the code and its one-cell border); the edge search stays within
#: one cell of the square's outline, so neither the code inside nor the card's edge outside is taken for it
_CELLS = 6
_EDGE_SAMPLES = 24


@dataclass(frozen=True, eq=False, kw_only=True)
class MarkerDetection:
    """One marker in one image."""

    #: the marker's id in its dictionary
    marker_id: int
    #: (4, 2) float64 pixel coordinates of the black square's corners, OpenCV's order (see the module)
    corners_px: np.ndarray


def aruco_dictionary(name: str) -> cv2.aruco.Dictionary:
    """OpenCV's predefined dictionary ``name`` (e.g. ``4X4_50``, ``6X6_250``, ``ARUCO_ORIGINAL``)."""
    key = "DICT_" + name.upper().removeprefix("DICT_")
    if not hasattr(cv2.aruco, key):
        known = sorted(k.removeprefix("DICT_") for k in dir(cv2.aruco) if k.startswith("DICT_") and "_" in k[5:])
        raise SplatError(f"unknown ArUco dictionary {name!r}; OpenCV's are {', '.join(known)}")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, key))


def detect_markers(
    image: np.ndarray, *, dictionary: str = DEFAULT_DICTIONARY, upsample: int = 2
) -> list[MarkerDetection]:
    """The markers of ``dictionary`` in ``image`` ((H, W, 3) RGB or (H, W) grey, uint8), sorted by id (a
    marker seen twice: the larger one). ``upsample``: the image is enlarged this many times (bicubic) before
    detection, which finds markers a few tens of pixels across (one of the sample's is found only so). Corners
    are then refined on the full-size image by fitting lines to the square's edges (on the sample's clean plates:
    0.1-0.3 px from the truth, against 0.2-1.6 px from OpenCV's ``CORNER_REFINE_SUBPIX`` alone)."""
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3):
        raise SplatError(f"marker detection needs an (H, W) or (H, W, 3) uint8 image, got {img.dtype} {img.shape}")
    grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
    if upsample > 1:
        grey = cv2.resize(grey, None, fx=upsample, fy=upsample, interpolation=cv2.INTER_CUBIC)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    # threshold windows up to 63 px (OpenCV stops at 23): a marker a few hundred pixels across, as a close-up
    # render of a splat has, has cells wider than 23 px
    params.adaptiveThreshWinSizeMax = 63
    detector = cv2.aruco.ArucoDetector(aruco_dictionary(dictionary), params)
    corners, ids, _ = detector.detectMarkers(grey)
    found: dict[int, np.ndarray] = {}
    for quad, marker_id in zip(corners, [] if ids is None else ids.ravel(), strict=True):
        # back to the original image's pixels: centres at integers in both, so scale about -0.5
        px = (np.asarray(quad, dtype=np.float64).reshape(4, 2) + 0.5) / max(upsample, 1) - 0.5
        key = int(marker_id)
        if key not in found or cv2.contourArea(px.astype(np.float32)) > cv2.contourArea(found[key].astype(np.float32)):
            found[key] = px
    grey_full = (cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img).astype(np.float32)
    return [MarkerDetection(marker_id=k, corners_px=_refine_by_edges(grey_full, found[k])) for k in sorted(found)]


def _edge_line(
    grey: np.ndarray, a: np.ndarray, b: np.ndarray, outward: np.ndarray, reach: float
) -> np.ndarray | None:
    """(4,): a point and the unit direction of the black-to-white edge near the segment a -> b, or None; fitted
    to, along each of a few normals, the subpixel point where the intensity crosses halfway from dark to light."""
    offsets = np.linspace(-reach, reach, max(int(reach * 8), 9))
    points = []
    for t in np.linspace(0.2, 0.8, _EDGE_SAMPLES):
        base = a + t * (b - a)
        xy = base[None] + offsets[:, None] * outward[None]
        map_x, map_y = (xy[:, i].astype(np.float32).reshape(1, -1) for i in (0, 1))
        profile = cv2.remap(grey, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)[0]
        dark, light = float(profile[: len(profile) // 3].mean()), float(profile[-len(profile) // 3 :].mean())
        if light - dark < 10.0:
            continue
        above = np.flatnonzero(profile >= (dark + light) / 2)
        if above.size == 0 or above[0] == 0:
            continue
        i = int(above[0])
        f = ((dark + light) / 2 - profile[i - 1]) / max(float(profile[i] - profile[i - 1]), 1e-6)
        points.append(base + (offsets[i - 1] + f * (offsets[i] - offsets[i - 1])) * outward)
    if len(points) < _EDGE_SAMPLES // 4:
        return None
    p = np.asarray(points)
    centre = p.mean(axis=0)
    direction = np.linalg.svd(p - centre)[2][0]
    return np.concatenate([centre, direction])


def _refine_by_edges(grey: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """The corners as intersections of lines fitted to the square's four edges (subpixel edge points along
    each side): a corner's own neighbourhood, all ``cornerSubPix`` sees, is a few pixels on a small marker;
    an edge has tens. Falls back to the given corners where an edge is not clear."""
    side = float(np.mean(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1)))
    reach = 0.8 * side / _CELLS
    centre = corners.mean(axis=0)
    lines = []
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        d = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
        normal = np.array([d[1], -d[0]])
        if np.dot(normal, (a + b) / 2 - centre) < 0:
            normal = -normal
        line = _edge_line(grey, a, b, normal, reach)
        if line is None:
            return corners
        lines.append(line)
    refined = np.empty_like(corners)
    for k in range(4):
        # corner k is where the edge into it (k-1 -> k) meets the edge out of it (k -> k+1)
        (p1, d1), (p2, d2) = (lines[k - 1][:2], lines[k - 1][2:]), (lines[k][:2], lines[k][2:])
        A = np.stack([d1, -d2], axis=1)
        if abs(np.linalg.det(A)) < 1e-6:
            return corners
        s_, _ = np.linalg.solve(A, p2 - p1)
        refined[k] = p1 + s_ * d1
    if np.max(np.linalg.norm(refined - corners, axis=1)) > 2 * reach:
        return corners
    return refined
