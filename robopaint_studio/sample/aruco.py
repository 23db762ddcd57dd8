"""The ArUco marker lying on the sample's table: its texture, its MuJoCo geom and its true corners.

A printed marker (dictionary ``4X4_50``, id 0, black square :data:`ARUCO_SIDE` on a white card) lies flat on the
table top, on the far (+y) side away from the person and off the hands' and the bottle's paths, so that every
camera of the rig sees it whole. It is what a splat is aligned by (:mod:`robopaint_studio.splat.triangulate`,
:mod:`robopaint_studio.splat.marker_align`); tests compare what they find with :func:`aruco_corners_world`.

Corner order is OpenCV's: the marker image's top-left, top-right, bottom-right, bottom-left (the order
``cv2.aruco.ArucoDetector.detectMarkers`` returns them in).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from robopaint_studio.paths import ASSETS_DIR
from robopaint_studio.sample.rig import TABLE_TOP_Z, make_rig

__all__ = [
    "ARUCO_CENTER_ROOM",
    "ARUCO_DICTIONARY",
    "ARUCO_ID",
    "ARUCO_SIDE",
    "aruco_corners_room",
    "aruco_corners_world",
    "aruco_scene_xml",
    "ensure_aruco_texture",
]

#: the OpenCV predefined dictionary, as named after ``cv2.aruco.DICT_``
ARUCO_DICTIONARY = "4X4_50"
ARUCO_ID = 0
#: side of the black square (metres), the size a detector is told
ARUCO_SIDE = 0.10
#: the 4x4 code plus its one-bit black border: 6 cells across the black square
_CELLS = 6
#: white card around the square, in cells (a detector needs a light quiet zone around the black border)
_MARGIN_CELLS = 1
#: card thickness (metres): thin enough to read as printed paper, thick enough not to z-fight the table top
_THICKNESS = 0.001
#: centre of the card's top face in the room frame (metres): far side of the table behind the cup, clear of the hands,
#: the bottle and the cup (see :mod:`.script`); every camera of the small rig sees it whole (found by a search
#: over table positions with depth renders at 8 times: seed 0, 71 of 72 camera-times unoccluded)
ARUCO_CENTER_ROOM = np.array([-0.15, 0.20, TABLE_TOP_Z + _THICKNESS])
#: texels per cell: sharp edges after the cameras' bilinear distortion warp
_TEXELS_PER_CELL = 32


def _card_half_size() -> float:
    return ARUCO_SIDE * (_CELLS + 2 * _MARGIN_CELLS) / _CELLS / 2


def ensure_aruco_texture() -> Path:
    """The card's texture (white margin, black-bordered marker), written to assets/scene/ when missing."""
    path = ASSETS_DIR / "scene" / f"aruco_{ARUCO_DICTIONARY.lower()}_{ARUCO_ID}.png"
    if path.exists():
        return path
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, f"DICT_{ARUCO_DICTIONARY}"))
    marker = cv2.aruco.generateImageMarker(dictionary, ARUCO_ID, _CELLS * _TEXELS_PER_CELL)
    pad = _MARGIN_CELLS * _TEXELS_PER_CELL
    card = cv2.copyMakeBorder(marker, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    cv2.imwrite(str(tmp), card)
    tmp.replace(path)
    return path


def aruco_corners_room() -> np.ndarray:
    """(4, 3) corners of the black square in the room frame (metres), OpenCV's order (see the module)."""
    h = ARUCO_SIDE / 2
    # MuJoCo maps a box face's 2d texture with image columns along +x and image rows along -y of the top face
    # (checked by detecting the marker in a render): top-left is (-x, +y)
    offsets = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
    return ARUCO_CENTER_ROOM + offsets


def aruco_corners_world(*, seed: int, full: bool = False) -> np.ndarray:
    """(4, 3) corners of the black square in the DF-2 world (metres) of the sample made with ``seed`` and
    ``full`` (the world is the rig's ``RGBD_0`` colour frame, which the seed places)."""
    T_world_room = make_rig(seed=seed, full=full).T_world_room
    corners = aruco_corners_room()
    return corners @ T_world_room[:3, :3].T + T_world_room[:3, 3]


def aruco_scene_xml() -> tuple[str, str]:
    """(asset, geom) MJCF snippets of the card: a texture and material, and a box on the table top."""
    texture = ensure_aruco_texture()
    half = _card_half_size()
    x, y, z = ARUCO_CENTER_ROOM
    asset = (
        f'<texture name="tex_aruco" type="2d" file="{texture}"/>'
        '<material name="mat_aruco" texture="tex_aruco" texrepeat="1 1" specular="0" shininess="0"/>'
    )
    geom = (
        f'<geom name="aruco_card" type="box" size="{half} {half} {_THICKNESS / 2}" '
        f'pos="{x} {y} {z - _THICKNESS / 2}" material="mat_aruco"/>'
    )
    return asset, geom
