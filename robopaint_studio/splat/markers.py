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
    detection, which finds markers a few tens of pixels across and halves the corner error of
    ``CORNER_REFINE_SUBPIX`` on them (measured on the sample: 0.5 -> 0.4 px mean, and one marker found only so)."""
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
    return [MarkerDetection(marker_id=k, corners_px=found[k]) for k in sorted(found)]
