"""An object's mesh as the robot scene paints it: vertices, faces, uv and the mesh file's own colour or texture.

    mesh = load_painted_mesh(path)              # vertices, faces, uv and the file's own appearance (or None)

:func:`load_painted_mesh` reads any format trimesh reads; ``appearance`` comes from its visual: a texture with
UVs (a material's image, glTF base colour texture), else one colour (the median of face / vertex colours,
which MuJoCo cannot draw per vertex, or a material's diffuse / base colour). A file without any (trimesh's
placeholder material) has none: :func:`~.object_colours.object_colours_from_cameras` gives those a colour.

Colours are RGB(A) in 0..1; textures (H, W, 3) uint8 RGB; vertices metres in the object frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, cast

import cv2
import numpy as np

__all__ = ["MAX_TEXTURE_PX", "MeshAppearance", "PaintedMesh", "load_painted_mesh"]

#: Textures are downsized to this many pixels on their longest side: painted views are at most a few hundred
#: pixels wide, and the model (texture included) is pickled to every export worker.
MAX_TEXTURE_PX = 1024


@dataclass(frozen=True)
class MeshAppearance:
    """A mesh file's own look: ``rgba`` (4,) in 0..1 and, for a textured mesh, ``texture`` (H, W, 3) uint8
    RGB with row 0 at v = 1 (as image files store it; ``rgba`` then multiplies it)."""

    rgba: tuple[float, float, float, float]
    texture: np.ndarray | None = None


@dataclass(frozen=True)
class PaintedMesh:
    """An object's mesh as the robot scene draws it: ``vertices`` (V, 3) metres in the object frame, ``faces``
    (F, 3), ``uv`` (V, 2) texture coordinates of a textured mesh (else None) and the file's ``appearance``
    (None: the file gives no colour)."""

    path: Path
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    appearance: MeshAppearance | None


def load_painted_mesh(path: str | Path) -> PaintedMesh:
    """Load a mesh file (metres, object frame) once per file version; later calls return the cached arrays
    (do not modify them)."""
    p = Path(path).resolve()
    return _load_cached(str(p), p.stat().st_mtime_ns)


@lru_cache(maxsize=32)
def _load_cached(path: str, mtime_ns: int) -> PaintedMesh:
    import trimesh

    # process=False: the vertices stay those of the file (and of the overlays, which load it the same way)
    # trimesh annotates load() as returning a Geometry; force="mesh" always gives a Trimesh.
    mesh = cast("trimesh.Trimesh", trimesh.load(path, force="mesh", process=False))
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    appearance, uv = _visual_appearance(mesh.visual, len(vertices))
    return PaintedMesh(Path(path), vertices, faces, uv, appearance)


def _visual_appearance(visual: Any, n_vertices: int) -> tuple[MeshAppearance | None, np.ndarray | None]:
    """(appearance or None, uv (V, 2) or None) of a trimesh visual."""
    from trimesh.visual.material import PBRMaterial, SimpleMaterial, empty_material

    kind = getattr(visual, "kind", None)
    if kind in ("face", "vertex"):
        colours = np.asarray(visual.face_colors if kind == "face" else visual.vertex_colors, dtype=np.float64)
        # MuJoCo has no per-vertex colour: one robust colour stands for them all
        return MeshAppearance(_rgba(np.median(colours, axis=0) / 255.0)), None
    if kind != "texture":
        return None, None
    mat = visual.material
    uv = None if visual.uv is None else np.asarray(visual.uv, dtype=np.float64)
    if uv is not None and uv.shape != (n_vertices, 2):
        uv = None
    if isinstance(mat, PBRMaterial):
        image = mat.baseColorTexture
        factor = None if mat.baseColorFactor is None else np.asarray(mat.baseColorFactor, np.float64) / 255.0
    elif isinstance(mat, SimpleMaterial):
        if _same_image(mat.image, empty_material().image):
            return None, None  # trimesh's stand-in for a file (an OBJ with UVs but no MTL) that names no material
        image, factor = mat.image, np.asarray(mat.diffuse, np.float64) / 255.0
        if image is not None:
            factor = None  # an MTL's Kd defaults to trimesh's grey; the image is the colour (as trimesh draws it)
    else:
        return None, None
    if image is not None and uv is not None:
        return MeshAppearance(_rgba(np.ones(4) if factor is None else factor), _texture_array(image)), uv
    if image is not None:  # an image without UVs: its median colour is the best one colour for it
        colour = np.median(_texture_array(image).reshape(-1, 3), axis=0) / 255.0
        return MeshAppearance(_rgba(colour if factor is None else colour * factor[:3])), None
    return (None, None) if factor is None else (MeshAppearance(_rgba(factor)), None)


def _rgba(c: np.ndarray) -> tuple[float, float, float, float]:
    c = np.clip(np.asarray(c, dtype=np.float64).ravel(), 0.0, 1.0)
    return (float(c[0]), float(c[1]), float(c[2]), float(c[3]) if c.size > 3 else 1.0)


def _same_image(a: Any, b: Any) -> bool:
    return a is not None and b is not None and a.size == b.size and a.tobytes() == b.tobytes()


def _texture_array(image: Any) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a PIL image, downsized to :data:`MAX_TEXTURE_PX`."""
    arr: np.ndarray = np.ascontiguousarray(np.asarray(image.convert("RGB"), dtype=np.uint8))
    s = MAX_TEXTURE_PX / max(arr.shape[:2])
    if s < 1:
        size = (max(1, round(arr.shape[1] * s)), max(1, round(arr.shape[0] * s)))
        arr = cv2.resize(arr, size, interpolation=cv2.INTER_AREA)
    return arr
