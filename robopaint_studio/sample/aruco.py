"""The ArUco markers lying on the sample's table: their textures, their MuJoCo geoms and their true corners.

Printed markers (dictionary ``4X4_50``, ids 0-3, black squares :data:`ARUCO_SIDE` on white cards) lie flat on
the table top, spread over it (a similarity from one 100 mm marker's corners is only good to about a degree;
four a table apart give a tenth of that) and off the hands', the bottle's and the cup's paths. They are what a
splat is aligned by (:mod:`robopaint_studio.splat.marker_align`); tests compare what is found with
:func:`aruco_corners_world`.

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
    "ARUCO_CENTERS_ROOM",
    "ARUCO_DICTIONARY",
    "ARUCO_SIDE",
    "aruco_corners_room",
    "aruco_corners_world",
    "aruco_scene_xml",
    "ensure_aruco_texture",
]

#: the OpenCV predefined dictionary, as named after ``cv2.aruco.DICT_``
ARUCO_DICTIONARY = "4X4_50"
#: side of the black square (metres), the size a detector is told
ARUCO_SIDE = 0.10
#: the 4x4 code plus its one-bit black border: 6 cells across the black square
_CELLS = 6
#: white card around the square, in cells (a detector needs a light quiet zone around the black border)
_MARGIN_CELLS = 1
#: card thickness (metres): thin enough to read as printed paper, thick enough not to z-fight the table top
_THICKNESS = 0.001
#: marker id -> centre of its card's top face in the room frame (metres), where most cameras of the small rig
#: see it whole most of the time (a search over table positions with depth renders at 8 times, seed 0): the far
#: side behind the cup, the far right, the near middle between the hands, the near right corner
ARUCO_CENTERS_ROOM: dict[int, np.ndarray] = {
    marker_id: np.array([x, y, TABLE_TOP_Z + _THICKNESS])
    for marker_id, (x, y) in enumerate(((-0.15, 0.20), (0.27, 0.15), (-0.05, -0.25), (0.45, -0.20)))
}
#: texels per cell: sharp edges after the cameras' bilinear distortion warp
_TEXELS_PER_CELL = 32


def _card_half_size() -> float:
    return ARUCO_SIDE * (_CELLS + 2 * _MARGIN_CELLS) / _CELLS / 2


def ensure_aruco_texture(marker_id: int) -> Path:
    """The texture of marker ``marker_id``'s card (white margin, black-bordered marker), written to
    assets/scene/ when missing."""
    path = ASSETS_DIR / "scene" / f"aruco_{ARUCO_DICTIONARY.lower()}_{marker_id}.png"
    if path.exists():
        return path
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, f"DICT_{ARUCO_DICTIONARY}"))
    marker = cv2.aruco.generateImageMarker(dictionary, marker_id, _CELLS * _TEXELS_PER_CELL)
    pad = _MARGIN_CELLS * _TEXELS_PER_CELL
    card = cv2.copyMakeBorder(marker, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    cv2.imwrite(str(tmp), card)
    tmp.replace(path)
    return path


def aruco_corners_room() -> dict[int, np.ndarray]:
    """Marker id -> (4, 3) corners of its black square in the room frame (metres), OpenCV's order (see the
    module)."""
    h = ARUCO_SIDE / 2
    # MuJoCo maps a box face's 2d texture with image columns along +x and image rows along -y of the top face
    # (checked by detecting the marker in a render): top-left is (-x, +y)
    offsets = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
    return {marker_id: centre + offsets for marker_id, centre in ARUCO_CENTERS_ROOM.items()}


def aruco_corners_world(*, seed: int, full: bool = False) -> dict[int, np.ndarray]:
    """Marker id -> (4, 3) corners of its black square in the DF-2 world (metres) of the sample made with
    ``seed`` and ``full`` (the world is the rig's ``RGBD_0`` colour frame, which the seed places)."""
    T_world_room = make_rig(seed=seed, full=full).T_world_room
    return {k: c @ T_world_room[:3, :3].T + T_world_room[:3, 3] for k, c in aruco_corners_room().items()}


def aruco_scene_xml() -> tuple[str, str]:
    """(assets, geoms) MJCF snippets of the cards: a texture and material each, and a box each on the table."""
    half = _card_half_size()
    assets, geoms = [], []
    for k, (x, y, z) in ARUCO_CENTERS_ROOM.items():
        assets.append(
            f'<texture name="tex_aruco_{k}" type="2d" file="{ensure_aruco_texture(k)}"/>'
            f'<material name="mat_aruco_{k}" texture="tex_aruco_{k}" texrepeat="1 1" specular="0" shininess="0"/>'
        )
        geoms.append(
            f'<geom name="aruco_card_{k}" type="box" size="{half} {half} {_THICKNESS / 2}" '
            f'pos="{x} {y} {z - _THICKNESS / 2}" material="mat_aruco_{k}"/>'
        )
    return "".join(assets), "".join(geoms)
