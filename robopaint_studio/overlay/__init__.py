"""Overlays: projecting glove, object, taxels and robot onto camera images (pure drawing functions)."""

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
]
