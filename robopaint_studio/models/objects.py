"""The bundled objects (bottle, cup): analytic solids of revolution with an exact signed distance, and their
meshes (``assets/objects/{bottle,cup}.obj`` are :meth:`RevolvedShape.write_obj` of these profiles).

A shape is a closed 2-D profile in the (r, z) half-plane (r >= 0) revolved about the local z axis. The
object frame has its origin at the centre of the base, z up along the axis; metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..paths import ASSETS_DIR

__all__ = ["MESH_SUFFIXES", "RevolvedShape", "bottle_shape", "cup_shape", "find_object_mesh"]

#: the mesh file types an object mesh is looked for with (trimesh reads them)
MESH_SUFFIXES: tuple[str, ...] = (".obj", ".ply", ".stl", ".glb", ".off")


@dataclass(frozen=True)
class RevolvedShape:
    """A solid of revolution: ``profile`` revolved about the object frame's z axis."""

    #: (M, 2) profile vertices (r, z), ordered, from the axis at the bottom to the axis at the top
    #: (the closing segment along the axis is implied).
    profile: np.ndarray

    def _polygon(self) -> np.ndarray:
        p = np.asarray(self.profile, dtype=np.float64)
        # Mirror across the axis so the 2-D polygon is closed and the signed distance is exact near r = 0.
        mirror = p[::-1].copy()
        mirror[:, 0] *= -1
        return np.concatenate([p, mirror])

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (metres, negative inside) of (N, 3) points in the object frame."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        q = np.stack([np.hypot(pts[:, 0], pts[:, 1]), pts[:, 2]], axis=1)  # (N, 2)
        poly = self._polygon()
        a = poly
        b = np.roll(poly, -1, axis=0)
        ab = b - a  # (S, 2)
        aq = q[:, None, :] - a[None]  # (N, S, 2)
        t = np.clip((aq * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-18), 0.0, 1.0)
        closest = a[None] + t[..., None] * ab[None]
        d = np.linalg.norm(q[:, None, :] - closest, axis=-1).min(axis=1)
        # Even-odd point in polygon.
        yi, yj = a[:, 1][None], b[:, 1][None]
        xi, xj = a[:, 0][None], b[:, 0][None]
        qx, qy = q[:, 0:1], q[:, 1:2]
        with np.errstate(divide="ignore", invalid="ignore"):
            cross = ((yi > qy) != (yj > qy)) & (qx < (xj - xi) * (qy - yi) / (yj - yi) + xi)
        inside = cross.sum(axis=1) % 2 == 1
        return np.where(inside, -d, d)

    @property
    def height(self) -> float:
        return float(np.max(self.profile[:, 1]))

    @property
    def radius(self) -> float:
        return float(np.max(self.profile[:, 0]))

    def mesh_arrays(self, segments: int = 48) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(vertices (V, 3), uv (V, 2), faces (F, 3)) of the revolved surface, seam duplicated for UVs."""
        p = np.asarray(self.profile, dtype=np.float64)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        v_coord = arc / arc[-1]
        ang = np.linspace(0.0, 2 * np.pi, segments + 1)
        vert_rows: list[list[float]] = []
        uv_rows: list[list[float]] = []
        for (r, z), v in zip(p, v_coord, strict=True):
            for k, a in enumerate(ang):
                vert_rows.append([r * np.cos(a), r * np.sin(a), z])
                uv_rows.append([k / segments, v])
        verts = np.array(vert_rows)
        uvs = np.array(uv_rows)
        faces: list[list[int]] = []
        n = segments + 1
        for i in range(len(p) - 1):
            for k in range(segments):
                a0, a1 = i * n + k, i * n + k + 1
                b0, b1 = (i + 1) * n + k, (i + 1) * n + k + 1
                if p[i, 0] > 1e-9:
                    faces.append([a0, a1, b1])
                if p[i + 1, 0] > 1e-9:
                    faces.append([a0, b1, b0])
        return verts, uvs, np.array(faces, dtype=np.int64)

    def write_obj(self, path: Path, segments: int = 48) -> None:
        verts, uvs, faces = self.mesh_arrays(segments)
        lines = ["# robopaint_studio sample object (revolved profile), metres, z up, origin at base centre"]
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in verts]
        lines += [f"vt {u:.5f} {v:.5f}" for u, v in uvs]
        lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in faces]
        Path(path).write_text("\n".join(lines) + "\n")


def bottle_shape(radius: float = 0.035, body: float = 0.16, height: float = 0.22) -> RevolvedShape:
    """A bottle: cylindrical body, conical shoulder, neck and cap (~7 cm diameter, 22 cm tall)."""
    neck_r = 0.0135
    prof = [
        (0.0, 0.0),
        (radius - 0.004, 0.0),
        (radius, 0.004),
        (radius, body),
        (neck_r + 0.002, body + 0.035),
        (neck_r, body + 0.04),
        (neck_r, height - 0.018),
        (neck_r + 0.0015, height - 0.016),
        (neck_r + 0.0015, height),
        (0.0, height),
    ]
    return RevolvedShape(np.array(prof))


def cup_shape(radius: float = 0.04, height: float = 0.09, wall: float = 0.004) -> RevolvedShape:
    """An open cup, 8 cm diameter."""
    prof = [
        (0.0, 0.0),
        (radius - 0.006, 0.0),
        (radius, height),
        (radius - wall, height),
        (radius - 0.006 - wall, wall),
        (0.0, wall),
    ]
    return RevolvedShape(np.array(prof))


def find_object_mesh(names: Sequence[str], dirs: Sequence[str | Path] = (ASSETS_DIR / "objects",)) -> Path | None:
    """The first ``<name><suffix>`` file (suffixes :data:`MESH_SUFFIXES`) in ``dirs``, trying each name in order."""
    for d in dirs:
        for name in names:
            for suffix in MESH_SUFFIXES:
                p = Path(d) / f"{name}{suffix}"
                if name and p.is_file():
                    return p
    return None
