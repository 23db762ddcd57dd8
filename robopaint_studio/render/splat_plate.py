"""A room's aligned 3D Gaussian Splatting scene as the background of a view: :class:`SplatPlates`.

The room stands still, so each view (its exact K, distortion, size and pose ``T_world_cam``) is rasterised once
(:func:`~robopaint_studio.splat.render_splat`, about a second on one core) and kept: in memory for the painter's
life, and on disk in the user cache (``paths.cache_dir("splat_plates")``, written atomically) keyed by the splat
file's content hash, the similarity ``S_world_splat`` and the camera, so a re-export, a re-render or the next
workstation session starts from the plate. A scene that is re-aligned (a new similarity) or re-captured (a new
file) gets new keys: nothing stale is ever shown.

The painter composites the robot and objects over the plate with a depth test against :attr:`SplatPlate.depth`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_open
from ..camera import Camera
from ..paths import cache_dir
from ..splat import GaussianSplat, SplatScene, load_gaussians, render_splat, transform_splat

__all__ = ["MIN_DEPTH_ALPHA", "SPLAT_PLATE_VERSION", "SplatPlate", "SplatPlates", "scene_identity", "splat_file_hash"]

#: bump when the rendering or the plate layout changes: older cached plates are then never read
SPLAT_PLATE_VERSION = 1
#: a pixel's splat depth is trusted (hides what is behind it) only where the splat covers at least this much of
#: it: a half-transparent fringe has a depth too, but the robot should show through it
MIN_DEPTH_ALPHA = 0.5
#: plates of other views kept in memory (views being edited: keep a few, not every pose tried)
_KEEP = 8
#: content hashes of splat files already read, by (path, size, mtime): a capture is hundreds of MB
_HASHES: dict[tuple[str, int, int], str] = {}


@dataclass(frozen=True, eq=False, kw_only=True)
class SplatPlate:
    """The splat scene seen from one view, at the view's size. Pixel (row y, column x) as in the view."""

    #: (h, w, 3) uint8 RGB (black where no Gaussian covers the pixel)
    rgb: np.ndarray
    #: (h, w) float32 metres along the view's optical axis; +inf where the splat covers the pixel less than
    #: :data:`MIN_DEPTH_ALPHA` (nothing there hides the robot)
    depth: np.ndarray


def splat_file_hash(path: str | Path) -> str:
    """SHA-256 (hex) of the splat file's bytes, remembered per (path, size, mtime) for this process."""
    file = Path(path).resolve()
    st = file.stat()
    known = (str(file), st.st_size, st.st_mtime_ns)
    digest = _HASHES.get(known)
    if digest is None:
        h = hashlib.sha256()
        with open(file, "rb") as f:
            for block in iter(lambda: f.read(1 << 22), b""):
                h.update(block)
        digest = _HASHES[known] = h.hexdigest()
    return digest


def scene_identity(scene: SplatScene) -> str:
    """A hex digest that changes when the scene's splat content or its ``S_world_splat`` does (what a plate, or
    an exported dataset painted over it, depends on)."""
    S = scene.S_world_splat
    h = hashlib.sha256(f"splat-scene:{splat_file_hash(scene.splat)}:".encode())
    h.update(np.asarray(S.matrix, dtype=np.float64).tobytes())
    return h.hexdigest()


def _view_key(identity: str, view: Camera, near: float) -> str:
    h = hashlib.sha256(f"v{SPLAT_PLATE_VERSION}:{identity}:{view.width}x{view.height}:{near!r}:".encode())
    for a in (view.K, view.dist, view.T_world_cam):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()[:32]


class SplatPlates:
    """The plates of ``scene`` for any view, each rasterised at most once (see the module docstring).
    ``cache``: also keep them on disk; ``near``: metres, Gaussians closer to a camera's plane are left out."""

    def __init__(self, scene: SplatScene, *, cache: bool = True, near: float = 0.01) -> None:
        self.scene, self.cache, self.near = scene, cache, near
        #: how many plates this object has rasterised (a plate from memory or the disk cache counts nothing)
        self.renders = 0
        self._identity: str | None = None
        self._world: GaussianSplat | None = None
        self._plates: dict[str, SplatPlate] = {}

    @property
    def identity(self) -> str:
        """:func:`scene_identity` of the scene (read once)."""
        if self._identity is None:
            self._identity = scene_identity(self.scene)
        return self._identity

    def world_splat(self) -> GaussianSplat:
        """The scene's splat moved into the world by ``S_world_splat`` (loaded once, on first use)."""
        if self._world is None:
            self._world = transform_splat(load_gaussians(path=self.scene.splat),
                                          S_world_splat=self.scene.S_world_splat)  # fmt: skip
        return self._world

    def cache_path(self, view: Camera) -> Path:
        """Where the plate of ``view`` is (or would be) cached on disk."""
        return cache_dir("splat_plates") / f"{_view_key(self.identity, view, self.near)}.npz"

    def plate(self, view: Camera) -> SplatPlate:
        """The plate of ``view``: from memory, else the disk cache, else rasterised (and cached)."""
        key = _view_key(self.identity, view, self.near)
        plate = self._plates.get(key)
        if plate is not None:
            return plate
        path = self.cache_path(view) if self.cache else None
        plate = None if path is None else _read_plate(path, view)
        if plate is None:
            image = render_splat(self.world_splat(), camera=view, near=self.near)
            self.renders += 1
            depth = np.where(image.alpha >= MIN_DEPTH_ALPHA, image.depth, np.float32(np.inf)).astype(np.float32)
            plate = SplatPlate(rgb=image.rgb_uint8(), depth=depth)
            if path is not None:
                with atomic_open(path, "wb") as f:
                    np.savez(f, rgb=plate.rgb, depth=plate.depth)
        for a in (plate.rgb, plate.depth):
            a.setflags(write=False)  # shared by every frame painted over it
        if len(self._plates) >= _KEEP:
            self._plates.clear()
        self._plates[key] = plate
        return plate


def _read_plate(path: Path, view: Camera) -> SplatPlate | None:
    """The cached plate at ``path``; None when there is none or it is unreadable or of another size (it is
    rendered again and rewritten)."""
    if not path.is_file():
        return None
    try:
        with np.load(path) as data:
            rgb, depth = np.asarray(data["rgb"]), np.asarray(data["depth"])
    except (OSError, ValueError, KeyError):
        return None
    h, w = view.height, view.width
    if rgb.shape != (h, w, 3) or rgb.dtype != np.uint8 or depth.shape != (h, w) or depth.dtype != np.float32:
        return None
    return SplatPlate(rgb=rgb, depth=depth)
