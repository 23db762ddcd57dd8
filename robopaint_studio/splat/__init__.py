"""3D Gaussian Splatting scenes on the CPU: load and write the INRIA ``.ply`` layout (:mod:`.ply`; the compact
``.splat`` in :mod:`.splat_file`, either by name in :mod:`.reader`) into a
:class:`GaussianSplat` (:mod:`.gaussians`), align it to the world by a similarity fitted to corresponding points
(:mod:`.align`; by ArUco markers seen by calibrated cameras and in the splat in :mod:`.marker_align`, with
:mod:`.markers`, :mod:`.triangulate`, :mod:`.splat_markers`; a room's alignment saved beside its data in
:mod:`.scene`), show it in a browser (:mod:`.display`), and render colour, coverage and
depth for any :class:`~robopaint_studio.camera.Camera`
(:mod:`.raster`: EWA projection in :mod:`.projection`, SH colour in :mod:`.sh`, tile compositing in
:mod:`.tiles`, lens distortion in :mod:`.distortion`).

Names are imported on first use: ``import robopaint_studio.splat.ply`` does not compile or load numba's kernels.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy_exports import lazy_getattr

if TYPE_CHECKING:
    from .align import Similarity, fit_similarity, transform_splat
    from .display import DisplayGaussians, display_gaussians, display_order
    from .distortion import DistortionWarp, distortion_warp, warp_image
    from .errors import SplatError
    from .gaussians import GaussianSplat, sh_degree_of
    from .marker_align import MarkerAlignment, align_splat_by_markers
    from .markers import DEFAULT_DICTIONARY, MarkerDetection, aruco_dictionary, detect_markers
    from .ply import load_ply, save_ply
    from .projection import LOW_PASS_PX2, MIN_ALPHA, ScreenGaussians, project_gaussians
    from .raster import SplatImage, render_splat
    from .reader import SPLAT_SUFFIXES, load_gaussians
    from .scene import SCENE_FILE, SCENE_VERSION, SplatScene, find_splat_scene
    from .sh import SH_C0, SH_C1, SH_C2, SH_C3, rotate_sh, sh_basis, sh_colors, view_colors
    from .splat_file import SPLAT_RECORD, load_splat_file, save_splat_file
    from .splat_markers import SplatMarker, find_splat_markers
    from .tiles import MAX_ALPHA, TILE, TRANSMITTANCE_STOP, bin_to_tiles, composite_tiles
    from .triangulate import TriangulatedMarker, TriangulatedPoint, triangulate_markers, triangulate_point

#: public name -> the module of this package that defines it
_MODULE_OF: dict[str, str] = {
    "DisplayGaussians": ".display",
    "DEFAULT_DICTIONARY": ".markers",
    "MarkerDetection": ".markers",
    "aruco_dictionary": ".markers",
    "detect_markers": ".markers",
    "MarkerAlignment": ".marker_align",
    "align_splat_by_markers": ".marker_align",
    "SplatMarker": ".splat_markers",
    "find_splat_markers": ".splat_markers",
    "TriangulatedMarker": ".triangulate",
    "TriangulatedPoint": ".triangulate",
    "triangulate_markers": ".triangulate",
    "triangulate_point": ".triangulate",
    "DistortionWarp": ".distortion",
    "GaussianSplat": ".gaussians",
    "LOW_PASS_PX2": ".projection",
    "MAX_ALPHA": ".tiles",
    "MIN_ALPHA": ".projection",
    "SH_C0": ".sh",
    "SH_C1": ".sh",
    "SH_C2": ".sh",
    "SH_C3": ".sh",
    "SCENE_FILE": ".scene",
    "SCENE_VERSION": ".scene",
    "SPLAT_RECORD": ".splat_file",
    "SPLAT_SUFFIXES": ".reader",
    "ScreenGaussians": ".projection",
    "Similarity": ".align",
    "SplatError": ".errors",
    "SplatImage": ".raster",
    "SplatScene": ".scene",
    "TILE": ".tiles",
    "TRANSMITTANCE_STOP": ".tiles",
    "bin_to_tiles": ".tiles",
    "composite_tiles": ".tiles",
    "display_gaussians": ".display",
    "display_order": ".display",
    "distortion_warp": ".distortion",
    "fit_similarity": ".align",
    "find_splat_scene": ".scene",
    "load_gaussians": ".reader",
    "load_ply": ".ply",
    "load_splat_file": ".splat_file",
    "project_gaussians": ".projection",
    "render_splat": ".raster",
    "rotate_sh": ".sh",
    "save_ply": ".ply",
    "save_splat_file": ".splat_file",
    "sh_basis": ".sh",
    "sh_colors": ".sh",
    "sh_degree_of": ".gaussians",
    "transform_splat": ".align",
    "view_colors": ".sh",
    "warp_image": ".distortion",
}

__all__ = [
    "DEFAULT_DICTIONARY",
    "MarkerDetection",
    "aruco_dictionary",
    "detect_markers",
    "MarkerAlignment",
    "align_splat_by_markers",
    "SplatMarker",
    "find_splat_markers",
    "TriangulatedMarker",
    "TriangulatedPoint",
    "triangulate_markers",
    "triangulate_point",
    "LOW_PASS_PX2",
    "MAX_ALPHA",
    "MIN_ALPHA",
    "SCENE_FILE",
    "SCENE_VERSION",
    "SH_C0",
    "SH_C1",
    "SH_C2",
    "SH_C3",
    "SPLAT_RECORD",
    "SPLAT_SUFFIXES",
    "TILE",
    "TRANSMITTANCE_STOP",
    "DisplayGaussians",
    "DistortionWarp",
    "GaussianSplat",
    "ScreenGaussians",
    "Similarity",
    "SplatError",
    "SplatImage",
    "SplatScene",
    "bin_to_tiles",
    "composite_tiles",
    "display_gaussians",
    "display_order",
    "distortion_warp",
    "find_splat_scene",
    "fit_similarity",
    "load_gaussians",
    "load_ply",
    "load_splat_file",
    "project_gaussians",
    "render_splat",
    "rotate_sh",
    "save_ply",
    "save_splat_file",
    "sh_basis",
    "sh_colors",
    "sh_degree_of",
    "transform_splat",
    "view_colors",
    "warp_image",
]


__getattr__ = lazy_getattr(__name__, _MODULE_OF)
