"""MuJoCo geoms as triangle meshes, for viewers that draw what the renderer draws (the viser scene, Rerun)."""

from __future__ import annotations

import mujoco
import numpy as np
import trimesh

__all__ = ["geom_mesh", "geom_poses"]


def geom_mesh(model: mujoco.MjModel, g: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices (V, 3) m, faces (F, 3)) of MuJoCo geom ``g`` in its own frame; None for planes and other
    shapes without a finite surface."""
    t = model.geom_type[g]
    size = model.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_MESH:
        m = model.geom_dataid[g]
        v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
        f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
        return model.mesh_vert[v0 : v0 + nv].astype(np.float64), model.mesh_face[f0 : f0 + nf].astype(np.int64)
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        mesh = trimesh.creation.box(extents=2 * size)
    elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    elif t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        mesh = trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=16)
    elif t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        mesh = trimesh.creation.capsule(radius=size[0], height=2 * size[1], count=[12, 12])
    elif t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        mesh.vertices *= size
    else:
        return None
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def geom_poses(data: mujoco.MjData, geoms: list[int]) -> np.ndarray:
    """(len(geoms), 4, 4) ``T_world_geom`` from MuJoCo's last forward kinematics."""
    T = np.zeros((len(geoms), 4, 4))
    T[:, :3, :3] = data.geom_xmat[geoms].reshape(-1, 3, 3)
    T[:, :3, 3] = data.geom_xpos[geoms]
    T[:, 3, 3] = 1.0
    return T
