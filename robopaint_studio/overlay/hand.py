"""Hand overlays: a hand model's skeleton, its taxels coloured by force and its wrist axes on one image.

Works for any :class:`robopaint_studio.models.kinematic_model.KinematicModel` (the glove or the DexH13): the
model is posed by ``q`` (its ``joint_names`` order) at ``T_world_base`` (= ``T_world_wrist @ T_WRIST_BASE``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import transform_points
from ..models.kinematic_model import KinematicModel
from .draw import CameraView, Color, draw_axes, draw_points, draw_skeleton, force_colors


@dataclass(frozen=True)
class HandLayers:
    """Which parts of a hand to draw."""

    skeleton: bool = True
    taxels: bool = True
    wrist_axes: bool = True


def draw_hand(
    image: np.ndarray,
    camera: CameraView,
    model: KinematicModel,
    *,
    q: np.ndarray,
    T_world_base: np.ndarray,
    T_world_wrist: np.ndarray | None = None,
    taxel_forces: np.ndarray | None = None,
    force_max: float = 1.0,
    color: Color = (255, 255, 255),
    layers: HandLayers = HandLayers(),
    scale: float = 1.0,
) -> np.ndarray:
    """Draw one posed hand. ``taxel_forces``: (N,) per-taxel force over all pads in ``model.pad_names`` order
    (None: taxels in the hand's colour)."""
    if layers.skeleton:
        links = model.link_poses(q)
        positions = {name: transform_points(T_world_base, T[:3, 3][None])[0] for name, T in links.items()}
        draw_skeleton(image, camera, positions, model.skeleton_edges(), color, thickness=max(1, round(2 * scale)),
                      scale=scale)
    if layers.taxels:
        taxels = transform_points(T_world_base, model.taxel_positions(q))
        colors = force_colors(taxel_forces, vmax=force_max) if taxel_forces is not None else color
        draw_points(image, camera, taxels, colors, radius=max(1, round(2 * scale)), scale=scale)
    if layers.wrist_axes and T_world_wrist is not None:
        draw_axes(image, camera, T_world_wrist, length=0.06, thickness=max(1, round(2 * scale)), scale=scale)
    return image
