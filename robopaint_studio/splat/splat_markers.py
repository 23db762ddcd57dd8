"""ArUco markers found in a splat, their corners in the splat's own frame: :func:`find_splat_markers`.

A capture's frame has no known up, scale or origin, so the views are chosen from the splat itself: where its
Gaussians are finest is where the capture went closest (the work surface); a plane fitted there gives the
surface and its normal. The splat is rendered looking straight at that plane from one side, then the other
when nothing was found (the wrong side shows the back of the floor, or the surface's Gaussians from behind,
mirrored, which no ArUco code matches); each marker found is rendered again
close up and face on (corners to a few hundredths of its side), and its corners are lifted to 3D by
intersecting their pixel rays with the plane of the Gaussians under the marker.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from robopaint_studio.camera import Camera
from robopaint_studio.geometry import look_at

from .errors import SplatError
from .gaussians import GaussianSplat
from .markers import DEFAULT_DICTIONARY, MarkerDetection, detect_markers
from .raster import render_splat

__all__ = ["SplatMarker", "find_splat_markers"]

#: the finest fraction of the Gaussians (by largest axis) taken as the closely captured surface
_FINE_FRACTION = 0.3
#: overview and close-up render sizes (pixels) and their focal length per width
_OVERVIEW_SIZE = (800, 600)
_CLOSE_SIZE = (320, 320)
_FOCAL_PER_WIDTH = 0.9
#: a close-up frames the marker this many times its side, square to the image: ArUco's contour test misses a
#: splat's slightly wavy edges on a marker that fills half the image, turned 45 degrees
_CLOSE_FRAMING = 3.0


@dataclass(frozen=True, eq=False, kw_only=True)
class SplatMarker:
    """A marker found in a splat."""

    marker_id: int
    #: (4, 3) corners in the splat frame (its units), OpenCV's corner order (see :mod:`.markers`)
    corners_splat: np.ndarray
    #: the virtual camera (splat frame) of the close-up the corners were read in, and what was detected in it
    camera: Camera
    detection: MarkerDetection


def _plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centroid, unit normal) of the least-squares plane through (N, 3) points."""
    centre = points.mean(axis=0)
    return centre, np.linalg.svd(points - centre, full_matrices=False)[2][2]


def _pinhole(name: str, size: tuple[int, int], T_splat_cam: np.ndarray) -> Camera:
    w, h = size
    f = _FOCAL_PER_WIDTH * w
    K = np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])
    return Camera(name=name, kind="virtual", K=K, dist=np.zeros(5), width=w, height=h, T_world_cam=T_splat_cam)


def _looking_down(
    centre: np.ndarray, up: np.ndarray, distance: float, image_up: np.ndarray | None = None
) -> np.ndarray:
    """T_splat_cam of a camera ``distance`` above ``centre`` along ``up``, looking straight at it, the image's
    up towards ``image_up`` (default: any direction in the plane)."""
    if image_up is None:
        image_up = np.cross(up, [1.0, 0.0, 0.0])
        if np.linalg.norm(image_up) < 0.1:
            image_up = np.cross(up, [0.0, 1.0, 0.0])
    return look_at(centre + distance * up, centre, up=image_up / np.linalg.norm(image_up))


def _work_surface(splat: GaussianSplat) -> tuple[np.ndarray, np.ndarray, float]:
    """(centre, a unit normal (either side), radius) of the finely captured surface, splat units."""
    if len(splat) < 100:
        raise SplatError(f"a splat of {len(splat)} Gaussians is too small to find markers in")
    size = splat.scales.max(axis=1)
    fine = splat.positions[size <= np.quantile(size, _FINE_FRACTION)].astype(np.float64)
    centre = np.median(fine, axis=0)
    # the plane of the fine Gaussians nearest the centre: the surface, not the objects standing on it
    radius = float(np.median(np.linalg.norm(fine - centre, axis=1)))
    centre, normal = _plane(fine[np.linalg.norm(fine - centre, axis=1) < 2 * radius])
    return centre, normal, 2 * radius


def _lift(splat: GaussianSplat, camera: Camera, corners_px: np.ndarray) -> np.ndarray:
    """(4, 3) splat-frame points of the corners: their pixel rays met with the plane of the Gaussians that
    project inside the quad, the front layer only. (Not the render's depth: it is the coverage-weighted mean
    along the ray, and the few per cent a flat layer lets through pull it towards the floor behind.)"""
    uv, z = camera.project(splat.positions)
    inside = np.isfinite(z) & (z > 0)
    quad = corners_px.astype(np.float32).reshape(-1, 1, 2)
    candidates = np.flatnonzero(inside)
    candidates = candidates[[cv2.pointPolygonTest(quad, (float(u), float(v)), False) >= 0
                             for u, v in uv[candidates]]]  # fmt: skip
    if candidates.size < 10:
        raise SplatError(f"{camera.name}: fewer than 10 Gaussians under the marker to place its corners by")
    side_px = float(np.mean(np.linalg.norm(corners_px - np.roll(corners_px, 1, axis=0), axis=1)))
    front = z[candidates].min()
    # a marker's side, in depth, from the front-most: the card, not the table below a see-through gap
    layer = candidates[z[candidates] <= front + side_px / camera.K[0, 0] * front * 0.25]
    T = np.asarray(camera.T_world_cam, dtype=np.float64)
    centre, normal = _plane(splat.positions[layer].astype(np.float64))
    K = camera.K
    rays_cam = np.stack([(corners_px[:, 0] - K[0, 2]) / K[0, 0], (corners_px[:, 1] - K[1, 2]) / K[1, 1],
                         np.ones(4)], axis=1)  # fmt: skip
    rays = rays_cam @ T[:3, :3].T
    origin = T[:3, 3]
    along = np.dot(centre - origin, normal) / (rays @ normal)
    return origin + rays * along[:, None]


def find_splat_markers(
    splat: GaussianSplat,
    *,
    dictionary: str = DEFAULT_DICTIONARY,
    background: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> dict[int, SplatMarker]:
    """The markers of ``dictionary`` on the splat's work surface (see the module), by id; empty when none is
    found. ``splat`` in its own frame (any units)."""
    centre, normal, radius = _work_surface(splat)
    for up in (normal, -normal):
        # the surface's radius (and a margin) fills half the overview's width
        overview = _pinhole("splat overview", _OVERVIEW_SIZE,
                            _looking_down(centre, up, 1.1 * radius * 2 * _FOCAL_PER_WIDTH))  # fmt: skip
        image = render_splat(splat, camera=overview, background=background)
        coarse_found = detect_markers(image.rgb_uint8(), dictionary=dictionary)
        if coarse_found:
            break
    found: dict[int, SplatMarker] = {}
    for coarse in coarse_found:
        corners = _lift(splat, overview, coarse.corners_px)
        side = float(np.mean(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1)))
        marker_centre, marker_normal = _plane(corners)
        if np.dot(marker_normal, up) < 0:
            marker_normal = -marker_normal
        distance = _CLOSE_FRAMING * side * _FOCAL_PER_WIDTH  # the side spans 1 / framing of the width
        # square to the image: the marker's top edge (corners 0 -> 1) along the image's rows
        T_splat_close = _looking_down(marker_centre, marker_normal, distance, image_up=corners[0] - corners[3])
        close = _pinhole(f"splat close-up of marker {coarse.marker_id}", _CLOSE_SIZE, T_splat_close)
        zoomed = render_splat(splat, camera=close, background=background)
        again = [d for d in detect_markers(zoomed.rgb_uint8(), dictionary=dictionary, upsample=1)
                 if d.marker_id == coarse.marker_id]  # fmt: skip
        if not again:  # seen from afar, not up close: keep the overview's corners
            found[coarse.marker_id] = SplatMarker(marker_id=coarse.marker_id, corners_splat=corners,
                                                  camera=overview, detection=coarse)  # fmt: skip
            continue
        found[coarse.marker_id] = SplatMarker(
            marker_id=coarse.marker_id, corners_splat=_lift(splat, close, again[0].corners_px),
            camera=close, detection=again[0],
        )  # fmt: skip
    return found
