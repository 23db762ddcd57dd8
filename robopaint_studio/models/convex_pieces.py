"""Convex pieces of an object mesh, for contact: MuJoCo collides a mesh geom as its convex hull, so a cup (or any
mesh that is not convex) is given as several convex pieces.

A mesh whose hull is within :data:`CONVEX_VOLUME_SLACK` of its own volume is taken as one piece (its hull);
otherwise it is split by CoACD (approximate convex decomposition, ``coacd`` from PyPI) with :data:`COACD_OPTIONS`
and a fixed seed. A decomposition is cached by the mesh file's content (sha256) and those options:

1. ``<mesh stem>.convex.npz`` beside the mesh (read only; the bundled meshes ship theirs, made by
   ``python -m robopaint_studio.models.convex_pieces assets/objects/*.obj``), if its recorded hash matches;
2. else ``cache_dir("convex")/<hash>.npz`` (written on first use, atomically).

Pieces are in the mesh's own frame (metres), each ``(vertices (V, 3), faces (F, 3))``.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..atomic import atomic_path
from ..errors import RobopaintError
from ..paths import cache_dir

__all__ = [
    "COACD_OPTIONS",
    "CONVEX_VOLUME_SLACK",
    "ConvexPiece",
    "ObjectMeshError",
    "convex_pieces",
    "decomposition_key",
]

#: CoACD's settings (their documented meanings): concavity threshold 0.08 (coarser than its 0.05 default: a
#: finger needs the cup's wall, not its fillets), no manifold remeshing (our meshes are open at the axis, and the
#: remesh cost ~10x), a bounded search, at most 16 pieces, seed 0 (deterministic).
COACD_OPTIONS: dict[str, object] = {
    "threshold": 0.08,
    "preprocess_mode": "off",
    "mcts_iterations": 60,
    "mcts_nodes": 10,
    "max_convex_hull": 16,
    "seed": 0,
}
#: hull volume / mesh volume below which a mesh counts as convex
CONVEX_VOLUME_SLACK = 1.05


class ObjectMeshError(RobopaintError, ValueError):
    """An object mesh file that is missing or holds no usable triangles."""


class ConvexPiece(NamedTuple):
    """One convex piece: ``vertices`` (V, 3) metres in the object frame, ``faces`` (F, 3) vertex indices."""

    vertices: np.ndarray
    faces: np.ndarray


def decomposition_key(mesh_path: str | Path) -> str:
    """The cache key of a mesh: sha256 of its bytes and of :data:`COACD_OPTIONS` (24 hex digits)."""
    h = hashlib.sha256(Path(mesh_path).read_bytes())
    h.update(json.dumps(COACD_OPTIONS, sort_keys=True).encode())
    return h.hexdigest()[:24]


def _load(path: Path, key: str) -> list[ConvexPiece] | None:
    try:
        with np.load(path) as z:
            if str(z["key"]) != key:
                return None
            counts = z["counts"]
            v, f = z["vertices"], z["faces"]
    except (OSError, KeyError, ValueError):
        return None
    pieces, vo, fo = [], 0, 0
    for nv, nf in counts:
        pieces.append(ConvexPiece(v[vo : vo + nv].astype(np.float64), f[fo : fo + nf].astype(np.int64)))
        vo, fo = vo + nv, fo + nf
    return pieces


def _save(path: Path, key: str, pieces: list[ConvexPiece]) -> None:
    counts = np.array([(len(p.vertices), len(p.faces)) for p in pieces], dtype=np.int64)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(
            fh,
            key=np.array(key),
            counts=counts,
            vertices=np.concatenate([p.vertices for p in pieces]).astype(np.float32),
            faces=np.concatenate([p.faces for p in pieces]).astype(np.int32),
        )


def _decompose(mesh_path: Path) -> list[ConvexPiece]:
    import trimesh

    try:
        mesh = trimesh.load(mesh_path, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise ObjectMeshError(f"{mesh_path}: not a readable mesh: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ObjectMeshError(f"{mesh_path}: no triangles (expected an object mesh in metres)")
    mesh.merge_vertices()
    hull = mesh.convex_hull
    volume = abs(float(mesh.volume))
    if volume > 0 and hull.volume <= CONVEX_VOLUME_SLACK * volume:
        return [ConvexPiece(np.asarray(hull.vertices, np.float64), np.asarray(hull.faces, np.int64))]
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)), **COACD_OPTIONS)
    return [ConvexPiece(np.asarray(v, np.float64), np.asarray(f, np.int64)) for v, f in parts]


def convex_pieces(mesh_path: str | Path) -> list[ConvexPiece]:
    """The convex pieces of the mesh file ``mesh_path`` (cached; see the module text)."""
    path = Path(mesh_path)
    if not path.is_file():
        raise ObjectMeshError(f"{path}: no such mesh file")
    key = decomposition_key(path)
    for candidate in (path.with_name(f"{path.stem}.convex.npz"), cache_dir("convex") / f"{key}.npz"):
        if candidate.is_file():
            pieces = _load(candidate, key)
            if pieces:
                return pieces
    pieces = _decompose(path)
    _save(cache_dir("convex") / f"{key}.npz", key, pieces)
    return pieces


def _main(paths: list[str]) -> None:
    """Write ``<stem>.convex.npz`` beside each mesh (how the bundled meshes' decompositions are made)."""
    for p in map(Path, paths):
        pieces = _decompose(p)
        _save(p.with_name(f"{p.stem}.convex.npz"), decomposition_key(p), pieces)
        print(f"{p}: {len(pieces)} convex piece(s)")


if __name__ == "__main__":
    _main(sys.argv[1:])
