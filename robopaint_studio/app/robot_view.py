"""The robot (arm + DexH13) of a :class:`~robopaint_studio.render.robot.RobotScene` in the viser scene: one
viser mesh per MuJoCo geom of the robot class, posed from MuJoCo's forward kinematics (``data.geom_xpos`` /
``geom_xmat`` after ``set_state``), so the 3D view shows exactly what the renderer draws."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import mujoco
import numpy as np
import trimesh
import viser

from ..geometry import matrix_to_pose7_wxyz
from ..render.robot import RobotScene

__all__ = ["RobotView", "geom_mesh"]

ROBOT_COLOR = (170, 175, 185)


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


class RobotView:
    """The robot geoms of ``scene`` under ``root`` on ``server``; :meth:`update` re-poses them from the
    scene's current MuJoCo state."""

    def __init__(self, server: viser.ViserServer, scene: RobotScene, *, root: str = "/robot") -> None:
        self.server, self.scene, self.root = server, scene, root
        model = scene.model
        self.geoms: list[int] = []
        self.handles: list[viser.MeshHandle] = []
        self.frame = server.scene.add_frame(root, show_axes=False)
        for g in sorted(scene.segment_ids["robot"]):
            mesh = geom_mesh(model, g)
            if mesh is None:
                continue
            rgba = model.geom_rgba[g]
            is_mesh = model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
            color = ROBOT_COLOR if is_mesh else (int(255 * rgba[0]), int(255 * rgba[1]), int(255 * rgba[2]))
            self.handles.append(
                server.scene.add_mesh_simple(f"{root}/geom_{g}", mesh[0], mesh[1], color=color, flat_shading=False)
            )
            self.geoms.append(g)
        mujoco.mj_kinematics(model, scene.data)  # a fresh MjData has no poses yet
        self.update()

    @contextlib.contextmanager
    def _atomic(self) -> Iterator[None]:
        with self.server.atomic():
            yield

    def update(self) -> None:
        """Pose every handle from ``scene.data`` (call after ``RobotScene.set_state`` / ``RobotPlayback.set_frame``)."""
        d = self.scene.data
        T = np.zeros((len(self.geoms), 4, 4))
        T[:, :3, :3] = d.geom_xmat[self.geoms].reshape(-1, 3, 3)
        T[:, :3, 3] = d.geom_xpos[self.geoms]
        T[:, 3, 3] = 1.0
        poses = matrix_to_pose7_wxyz(T)
        with self._atomic():
            for h, p in zip(self.handles, poses, strict=True):
                h.position, h.wxyz = p[:3], p[3:]

    @property
    def visible(self) -> bool:
        return bool(self.frame.visible)

    @visible.setter
    def visible(self, on: bool) -> None:
        self.frame.visible = on

    def remove(self) -> None:
        self.frame.remove()  # and every geom under it
