"""The episode's objects as the retargeting's penetration term sees them: each object the union of its mesh's
convex pieces (:mod:`robopaint_studio.models.convex_pieces`, the pieces the physics check collides), each piece
the intersection of its hull's half-spaces.

The table (when the episode places it: :func:`~robopaint_studio.episode.estimate_table_pose` from its objects'
resting poses) is one more object, named :data:`TABLE`: the half-space under its top, within
:data:`TABLE_RADIUS` of its centre. An open DexH13 reaching for a bottle at its base otherwise goes through it.

The signed distance of a point p (object frame) to a piece is ``max_j (n_j . p + d_j)`` over its planes (n_j
outward unit normals): exact inside the piece, where the penetration term acts, and a lower bound outside
(exact over each face). To an object it is the minimum over its pieces. Object frame = the mesh's frame (the
recorded object pose places the mesh), metres.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.spatial import ConvexHull

from robopaint_studio.models.convex_pieces import ObjectMeshError, convex_pieces

__all__ = ["TABLE", "TABLE_RADIUS", "ObjectHulls", "hull_planes", "object_hulls", "objects_within"]

#: the table's name among the hulls' objects (its frame: the table top, z up)
TABLE = "table"
#: how far (m) from its estimated centre the table extends (a lab table top is ~1-2 m across)
TABLE_RADIUS = 1.0

_log = logging.getLogger(__name__)


class ObjectHulls(NamedTuple):
    """Objects' convex pieces as half-spaces, stacked for the compiled penetration term (object k's pieces are
    ``object_pieces[k]:object_pieces[k + 1]``, piece i's planes ``piece_planes[i]:piece_planes[i + 1]``)."""

    #: the objects' track names, in the order of their poses in the retargeting inputs
    names: tuple[str, ...]
    #: (L, 4) planes ``(n, d)`` in their object's frame: ``n . p + d`` is the signed distance to the plane
    planes: np.ndarray
    #: (P + 1,) each piece's range of planes
    piece_planes: np.ndarray
    #: (K + 1,) each object's range of pieces
    object_pieces: np.ndarray
    #: (P, 4) each piece's bounding sphere: centre (object frame) and radius, metres
    piece_spheres: np.ndarray
    #: (K, 4) each object's bounding sphere
    object_spheres: np.ndarray

    @property
    def n_objects(self) -> int:
        return len(self.names)

    def signed_distance(self, k: int, points: np.ndarray) -> np.ndarray:
        """(n,) signed distance (m, negative inside) of (n, 3) points in object ``k``'s frame (exact inside)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        best = np.full(len(p), np.inf)
        for i in range(self.object_pieces[k], self.object_pieces[k + 1]):
            pl = self.planes[self.piece_planes[i] : self.piece_planes[i + 1]]
            best = np.minimum(best, (p @ pl[:, :3].T + pl[:, 3]).max(axis=1))
        return best


def hull_planes(vertices: np.ndarray) -> np.ndarray:
    """(F, 4) the distinct face planes ``(n, d)`` of the convex hull of ``vertices`` (V, 3): outward unit
    normals n, ``n . p + d <= 0`` inside (coplanar triangles merged)."""
    eq = ConvexHull(np.asarray(vertices, dtype=np.float64)).equations
    _, first = np.unique(np.round(eq, 7), axis=0, return_index=True)
    return np.ascontiguousarray(eq[np.sort(first)])


@lru_cache(maxsize=32)
def _mesh_hulls(mesh_path: Path, mtime_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(planes (L, 4), per-piece plane counts (P,), piece spheres (P, 4)) of one mesh file."""
    planes, counts, spheres = [], [], []
    for piece in convex_pieces(mesh_path):
        planes.append(hull_planes(piece.vertices))
        counts.append(len(planes[-1]))
        lo, hi = piece.vertices.min(axis=0), piece.vertices.max(axis=0)
        centre = (lo + hi) / 2
        spheres.append([*centre, float(np.linalg.norm(piece.vertices - centre, axis=1).max())])
    return np.concatenate(planes), np.array(counts), np.array(spheres, dtype=np.float64)


def object_hulls(meshes: Mapping[str, str | Path], *, table: bool = False) -> tuple[ObjectHulls | None, list[str]]:
    """The hulls of ``{track name: mesh file}`` (cached per file), then the :data:`TABLE` when ``table``, and
    notes on meshes left out (unreadable: that object gets no penetration term); None when there is nothing."""
    names: list[str] = []
    planes, counts, spheres, n_pieces, notes = [], [], [], [0], []
    if table:
        names.append(TABLE)
        planes.append(np.array([[0.0, 0.0, 1.0, 0.0]]))
        counts.append(np.array([1]))
        spheres.append(np.array([[0.0, 0.0, 0.0, TABLE_RADIUS]]))
        n_pieces.append(1)
    for name, mesh in meshes.items():
        path = Path(mesh)
        try:
            pl, cnt, sph = _mesh_hulls(path, path.stat().st_mtime_ns)
        except (ObjectMeshError, OSError) as exc:
            notes.append(f"object {name!r}: no penetration term ({exc})")
            _log.warning(notes[-1])
            continue
        names.append(name)
        planes.append(pl)
        counts.append(cnt)
        spheres.append(sph)
        n_pieces.append(n_pieces[-1] + len(cnt))
    if not names:
        return None, notes
    piece_spheres = np.concatenate(spheres)
    obj_spheres = []
    for k in range(len(names)):
        s = piece_spheres[n_pieces[k] : n_pieces[k + 1]]
        lo, hi = (s[:, :3] - s[:, 3:]).min(axis=0), (s[:, :3] + s[:, 3:]).max(axis=0)
        centre = (lo + hi) / 2
        obj_spheres.append([*centre, float((np.linalg.norm(s[:, :3] - centre, axis=1) + s[:, 3]).max())])
    hulls = ObjectHulls(
        names=tuple(names),
        planes=np.ascontiguousarray(np.concatenate(planes)),
        piece_planes=np.concatenate([[0], np.cumsum(np.concatenate(counts))]).astype(np.int64),
        object_pieces=np.array(n_pieces, dtype=np.int64),
        piece_spheres=np.ascontiguousarray(piece_spheres),
        object_spheres=np.array(obj_spheres, dtype=np.float64),
    )
    return hulls, notes


def objects_within(hulls: ObjectHulls, T_object_world: np.ndarray, point: np.ndarray, reach: float) -> np.ndarray:
    """(K,) bool: the objects with a valid pose (``T_object_world`` (K, 4, 4), NaN: not valid) whose bounding
    sphere comes within ``reach`` (m) of the world ``point`` (3,)."""
    p = T_object_world[:, :3, :3] @ np.asarray(point, dtype=np.float64) + T_object_world[:, :3, 3]
    with np.errstate(invalid="ignore"):
        dist = np.linalg.norm(p - hulls.object_spheres[:, :3], axis=1)
        return dist < hulls.object_spheres[:, 3] + reach
