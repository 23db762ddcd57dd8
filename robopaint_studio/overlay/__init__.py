"""Overlays: projecting glove, object, taxels and robot onto camera images (batched drawing primitives in
:mod:`.draw`), one frame's shared world geometry (:mod:`.frame_geometry`) and composed camera views
(:mod:`.compose`)."""

from .compose import OverlayLayers, compose_camera_view, render_camera_thumbnail
from .draw import (
    colormap_legend,
    draw_axes,
    draw_mesh_outline,
    draw_points,
    draw_projected_segments,
    draw_segments,
    draw_skeleton,
    force_colors,
    stamp_points,
)
from .frame_geometry import DexPose, FrameGeometry, HandGeometry, OverlayModels, frame_geometry

__all__ = [
    "colormap_legend",
    "draw_axes",
    "draw_mesh_outline",
    "draw_points",
    "draw_projected_segments",
    "draw_segments",
    "draw_skeleton",
    "force_colors",
    "stamp_points",
    "DexPose",
    "FrameGeometry",
    "HandGeometry",
    "OverlayLayers",
    "OverlayModels",
    "compose_camera_view",
    "frame_geometry",
    "render_camera_thumbnail",
]
