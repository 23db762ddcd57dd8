"""Overlays: projecting glove, object, taxels and robot onto camera images (pure drawing functions), one
frame's shared world geometry (:mod:`.frame_geometry`) and composed camera views (:mod:`.compose`)."""

from .compose import OverlayLayers, camera_view, compose_camera_view, render_camera_thumbnail
from .draw import (
    CameraView,
    colormap_legend,
    draw_axes,
    draw_mesh_outline,
    draw_points,
    draw_segments,
    draw_skeleton,
    force_colors,
)
from .frame_geometry import DexPose, FrameGeometry, HandGeometry, OverlayModels, frame_geometry
from .hand import HandLayers, draw_hand

__all__ = [
    "HandLayers",
    "draw_hand",
    "CameraView",
    "colormap_legend",
    "draw_axes",
    "draw_mesh_outline",
    "draw_points",
    "draw_segments",
    "draw_skeleton",
    "force_colors",
    "DexPose",
    "FrameGeometry",
    "HandGeometry",
    "OverlayLayers",
    "OverlayModels",
    "camera_view",
    "compose_camera_view",
    "frame_geometry",
    "render_camera_thumbnail",
]
