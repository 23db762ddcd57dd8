"""Points on a hand's collision surface, for the retargeting's penetration term: the URDF's ``<collision>``
geometry (the same geometry the physics check collides) sampled at about :data:`SURFACE_SPACING`.

A box is sampled on a regular grid of each face, corners and edges included (a box enters an object corner or
edge first); a sphere, cylinder or mesh by trimesh's even surface sampling (seed 0: the same points every
time) plus its vertices. A mesh whose file cannot be found is left out and named in the returned notes.
Points are in the link's frame, metres.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

__all__ = ["SURFACE_SPACING", "LinkSurfacePoints", "box_surface_grid", "collision_surface_points"]

#: the spacing (m) of the surface samples: every phalanx face (~16 mm wide) gets three across; a face flat on a
#: 35 mm radius bottle misses its deepest point by at most spacing^2 / (8 r) = 0.4 mm
SURFACE_SPACING = 0.01


class LinkSurfacePoints(NamedTuple):
    """The collision surface samples of one link: ``link`` its URDF name, ``points`` (n, 3) in its frame."""

    link: str
    points: np.ndarray


def box_surface_grid(size: np.ndarray, *, spacing: float = SURFACE_SPACING) -> np.ndarray:
    """(n, 3) points on the surface of a box of ``size`` (3,) centred at the origin: each face a grid of at
    most ``spacing``, corners and edges included, no point twice."""
    size = np.asarray(size, dtype=np.float64)
    axes = [np.linspace(-s / 2, s / 2, max(2, math.ceil(s / spacing) + 1)) for s in size]
    pts = []
    for k in range(3):
        a, b = [axes[i] for i in range(3) if i != k]
        u, v = np.meshgrid(a, b, indexing="ij")
        for sign in (-1.0, 1.0):
            face = np.zeros((u.size, 3))
            face[:, [i for i in range(3) if i != k]] = np.stack([u.ravel(), v.ravel()], axis=1)
            face[:, k] = sign * size[k] / 2
            pts.append(face)
    return np.unique(np.round(np.concatenate(pts), 12), axis=0)


def _sampled(mesh: object, spacing: float) -> np.ndarray:
    import trimesh

    assert isinstance(mesh, trimesh.Trimesh)
    count = max(8, math.ceil(float(mesh.area) / spacing**2))
    samples, _ = trimesh.sample.sample_surface_even(mesh, count, radius=spacing / 2, seed=0)
    return np.concatenate([np.asarray(mesh.vertices), np.asarray(samples)])


def collision_surface_points(
    urdf_path: str | Path, *, spacing: float = SURFACE_SPACING
) -> tuple[list[LinkSurfacePoints], list[str]]:
    """The ``<collision>`` surface samples of every link of ``urdf_path`` (links without collision geometry are
    left out) and notes on geometry left out."""
    import trimesh
    import yourdfpy

    urdf_path = Path(urdf_path)
    robot = yourdfpy.URDF.load(str(urdf_path), load_meshes=False, build_scene_graph=False)
    out: list[LinkSurfacePoints] = []
    notes: list[str] = []
    for name, link in robot.link_map.items():
        parts = []
        for col in link.collisions:
            geom = col.geometry
            if geom.box is not None:
                local = box_surface_grid(np.asarray(geom.box.size), spacing=spacing)
            elif geom.sphere is not None:
                local = _sampled(trimesh.creation.icosphere(subdivisions=2, radius=geom.sphere.radius), spacing)
            elif geom.cylinder is not None:
                cyl = trimesh.creation.cylinder(radius=geom.cylinder.radius, height=geom.cylinder.length)
                local = _sampled(cyl, spacing)
            elif geom.mesh is not None:
                file = Path(str(geom.mesh.filename).removeprefix("file://"))
                file = file if file.is_absolute() else urdf_path.parent / file
                if not file.is_file():
                    notes.append(f"{urdf_path}: link {name!r}: collision mesh {geom.mesh.filename} not found: left out")
                    continue
                mesh = trimesh.load(file, force="mesh")
                if geom.mesh.scale is not None:
                    mesh.apply_scale(np.asarray(geom.mesh.scale, dtype=np.float64))
                local = _sampled(mesh, spacing)
            else:
                continue
            T = np.eye(4) if col.origin is None else np.asarray(col.origin, dtype=np.float64)
            parts.append(local @ T[:3, :3].T + T[:3, 3])
        if parts:
            out.append(LinkSurfacePoints(name, np.concatenate(parts)))
    return out, notes
