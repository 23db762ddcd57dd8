"""A splat aligned to the world by ArUco markers seen in both: :func:`align_splat_by_markers`.

The markers' corners are detected in images of two or more calibrated cameras (:mod:`.markers`) and
triangulated to the world (:mod:`.triangulate`), found again in renders of the splat (:mod:`.splat_markers`),
and the similarity ``S_world_splat`` is fitted to the corners of the markers seen in both (:mod:`.align`,
residual in mm). The images are the caller's (a room is static: an episode's clean plates serve), so this
module needs no episode.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robopaint_studio.camera import Camera

from .align import Similarity, fit_similarity
from .errors import SplatError
from .gaussians import GaussianSplat
from .markers import DEFAULT_DICTIONARY, MarkerDetection, detect_markers
from .scene import SplatScene
from .splat_markers import SplatMarker, find_splat_markers
from .triangulate import TriangulatedMarker, triangulate_markers

__all__ = ["MarkerAlignment", "align_splat_by_markers"]

#: a triangulated marker whose mean side is further than this from the size given is refused: the size or
#: the calibration is wrong, and the fit would silently be off in scale
_SIDE_TOLERANCE = 0.05


@dataclass(frozen=True, eq=False, kw_only=True)
class MarkerAlignment:
    """What an alignment found and fitted."""

    #: the splat's scene (not saved: see :meth:`SplatScene.save`)
    scene: SplatScene
    #: camera name -> the marker ids detected in its image
    markers_per_camera: dict[str, tuple[int, ...]]
    #: marker id -> its corners in the world, from the cameras
    world_markers: dict[int, TriangulatedMarker]
    #: marker id -> its corners in the splat frame
    splat_markers: dict[int, SplatMarker]
    #: the ids fitted (seen in both)
    fitted_ids: tuple[int, ...]

    @property
    def S_world_splat(self) -> Similarity:
        """The fitted similarity (residual in mm)."""
        return self.scene.S_world_splat


def _check_sides(world: Mapping[int, TriangulatedMarker], marker_side: float, label: str) -> None:
    for marker_id, marker in world.items():
        c = marker.corners_world
        side = float(np.mean(np.linalg.norm(c - np.roll(c, 1, axis=0), axis=1)))
        if abs(side - marker_side) > _SIDE_TOLERANCE * marker_side:
            raise SplatError(
                f"{label}: marker {marker_id} triangulates to a {side * 1000:.1f} mm side in "
                f"{', '.join(marker.cameras)}, not the {marker_side * 1000:.1f} mm given: wrong --marker-size-mm "
                "or a bad calibration"
            )


def align_splat_by_markers(
    *,
    splat: GaussianSplat,
    splat_path: str | Path,
    images: Mapping[str, np.ndarray],
    cameras: Mapping[str, Camera],
    marker_side: float,
    dictionary: str = DEFAULT_DICTIONARY,
    label: str = "the cameras",
) -> MarkerAlignment:
    """``splat`` (read from ``splat_path``, in its own frame) aligned to the world of ``cameras`` by the
    markers of ``dictionary`` (black square ``marker_side`` metres) in ``images`` (camera name -> (H, W, 3)
    uint8 RGB at that camera's calibration size). ``label`` names where the images came from in errors and in
    the scene's ``source``. Raises :class:`SplatError` when no marker is seen by 2 cameras, none is found in
    the splat, none is in both, or a marker's triangulated size is not ``marker_side``."""
    detections: dict[str, list[MarkerDetection]] = {}
    for name, image in images.items():
        cam = cameras[name]
        if image.shape[:2] != (cam.height, cam.width):
            raise SplatError(f"{label}: the image of {name} is {image.shape[1]} x {image.shape[0]}, its "
                             f"calibration {cam.width} x {cam.height}")  # fmt: skip
        detections[name] = detect_markers(image, dictionary=dictionary)
    per_camera = {name: tuple(d.marker_id for d in found) for name, found in detections.items()}
    world = triangulate_markers(detections=detections, cameras=cameras)
    if not world:
        seen = "; ".join(f"{n}: {', '.join(map(str, ids)) or 'none'}" for n, ids in per_camera.items())
        raise SplatError(f"{label}: no ArUco {dictionary} marker is seen by 2 or more cameras ({seen})")
    _check_sides(world, marker_side, label)
    in_splat = find_splat_markers(splat, dictionary=dictionary)
    if not in_splat:
        raise SplatError(f"{Path(splat_path)}: no ArUco {dictionary} marker found in renders of the splat's "
                         "finest surface (a marker must lie on it, captured sharply)")  # fmt: skip
    common = tuple(sorted(set(world) & set(in_splat)))
    if not common:
        raise SplatError(f"{Path(splat_path)}: the splat shows markers {sorted(in_splat)}, {label} show "
                         f"{sorted(world)}: none in both")  # fmt: skip
    S = fit_similarity(source_points=np.concatenate([in_splat[k].corners_splat for k in common]),
                       target_points=np.concatenate([world[k].corners_world for k in common]))  # fmt: skip
    cams = sorted({c for k in common for c in world[k].cameras})
    scene = SplatScene(
        splat=Path(splat_path).resolve(), S_world_splat=S, points=4 * len(common),
        source=f"ArUco {dictionary} ids {', '.join(map(str, common))} in {', '.join(cams)} of {label}",
    )  # fmt: skip
    return MarkerAlignment(scene=scene, markers_per_camera=per_camera, world_markers=world,
                           splat_markers=in_splat, fitted_ids=common)  # fmt: skip
