"""The robot (arm + DexH13) of a :class:`~robopaint_studio.render.robot.RobotScene` in the viser scene: one
viser mesh per MuJoCo geom of the robot class, posed from MuJoCo's forward kinematics (``data.geom_xpos`` /
``geom_xmat`` after ``set_state``), so the 3D view shows exactly what the renderer draws."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import mujoco
import viser

from ..geometry import matrix_to_pose7_wxyz
from ..render.geom_mesh import geom_mesh, geom_poses
from ..render.robot import RobotScene

__all__ = ["RobotView"]

ROBOT_COLOR = (170, 175, 185)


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
        poses = matrix_to_pose7_wxyz(geom_poses(self.scene.data, self.geoms))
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
