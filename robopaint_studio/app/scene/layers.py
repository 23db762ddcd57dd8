"""The 3D scene's layers (:class:`SceneLayers`: one group node each), its colours and the small conversions every
part of it uses (a 4x4 as viser's position + ``wxyz`` quaternion, a name as a node name)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from ...geometry import matrix_to_pose7_wxyz

if TYPE_CHECKING:
    pass

__all__ = [
    "DEX_OPACITY",
    "DEFAULT_LAYERS",
    "GLOVE_OPACITY",
    "LAYER_GROUPS",
    "OBJECT_COLORS",
    "SKELETON_COLORS",
    "TABLE_COLOR",
    "VIRTUAL_COLOR",
    "SceneLayers",
    "frustum_fov_aspect",
    "node_name",
    "position_wxyz",
]

GLOVE_OPACITY = 0.9
DEX_OPACITY = 0.6
SKELETON_COLORS = {"glove": (255, 215, 0), "dexh13": (255, 70, 200)}
OBJECT_COLORS = ((60, 200, 110), (230, 140, 60), (90, 160, 255), (220, 90, 90))
TABLE_COLOR = (150, 112, 75)
VIRTUAL_COLOR = (230, 120, 20)


@dataclass(frozen=True)
class SceneLayers:
    """Visibility of each layer of the 3D scene (each is a group node's ``.visible``, except
    ``camera_images``: whether the frustums show their thumbnails)."""

    world_frame: bool = True
    robot_base: bool = True
    table: bool = True
    cameras: bool = True
    camera_images: bool = True
    glove: bool = True
    glove_skeleton: bool = False
    glove_taxels: bool = True
    objects: bool = True
    dexh13: bool = True
    dex_skeleton: bool = False
    dex_taxels: bool = True
    correspondence: bool = True
    pad_forces: bool = True
    wrist_axes: bool = True


#: every layer shown as :class:`SceneLayers` defaults it (a scene's starting toggles)
DEFAULT_LAYERS = SceneLayers()

#: the layers that are a group node (all but ``camera_images``)
LAYER_GROUPS: tuple[str, ...] = tuple(f.name for f in fields(SceneLayers) if f.name != "camera_images")


def frustum_fov_aspect(K: np.ndarray, width: int, height: int) -> tuple[float, float]:
    """(vertical field of view in rad, width / height) of a pinhole camera (distortion ignored)."""
    return float(2.0 * np.arctan2(0.5 * height, K[1, 1])), float(width / height)


def position_wxyz(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), wxyz (4,)) of a 4x4."""
    p = matrix_to_pose7_wxyz(T)
    return p[:3], p[3:]


def node_name(name: str) -> str:
    """``name`` as one viser node-path component (what is not alphanumeric or ``-_.`` becomes ``_``)."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
