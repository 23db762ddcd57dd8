"""The workstation's robot: its meshes in the 3D scene, the arm, where its base stands (fields or a gizmo;
the arm IK re-solved in a worker thread), and the frames it cannot reach or where it hides the hand."""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

import numpy as np
import viser

from ...geometry import matrix_to_pose7_wxyz, pose7_wxyz_to_matrix
from ..panels.cameras import show_pose
from ..panels.robot import fill_occlusion, fill_reach
from ..robot_view import RobotView
from .timeline import TimelineNavigation

if TYPE_CHECKING:
    from ...render.occlusion import OcclusionReport
    from ...render.playback import RobotPlayback

__all__ = ["RobotPlacement"]


class RobotPlacement(TimelineNavigation):
    """The Robot tab's actions and the studio's robot events (a new arm solution, an occlusion report)."""

    def _init_robot(self) -> None:
        self.robot_view = None
        self._base_gizmo: viser.TransformControlsHandle | None = None

    def _on_robot(self, playback: RobotPlayback) -> None:
        """A new arm solution: (re)build the robot's meshes when its model changed, show the reach."""
        with self.server.atomic():
            # the reach first: whoever sees the new robot view (a test waiting for it) finds its reach filled
            fill_reach(self.robot, playback)
            if self.robot_view is None or self.robot_view.scene is not playback.scene:
                if self.robot_view is not None:
                    self.robot_view.remove()
                self.robot_view = RobotView(self.server, playback.scene)
                self.robot_view.visible = bool(self.robot.show.value)
            self._refresh_marks()
            show_pose(self.robot.position, self.robot.rpy_deg, playback.scene.T_world_robotbase)
            if self.scene is not None:
                self.scene.set_robot_base(playback.scene.T_world_robotbase)
        if self._base_gizmo is not None:
            self.show_base_gizmo(True)
        self.renderer.submit(self.studio.frame)

    def _on_occlusion(self, report: OcclusionReport | None) -> None:
        fill_occlusion(self.robot, report, threshold=self.studio.occlusion_threshold)
        self._refresh_marks()

    def show_robot(self, on: bool) -> None:
        if self.robot_view is not None:
            self.robot_view.visible = on

    def set_arm(self, arm: str) -> None:
        threading.Thread(target=lambda: self.act(lambda s: s.set_arm(arm)), name="arm-ik", daemon=True).start()

    def set_robot_base(self, T_world_robotbase: np.ndarray | None) -> threading.Thread:
        """Move the robot base (None: default placement); the arm IK is re-solved in a worker thread."""
        t = threading.Thread(
            target=lambda: self.act(lambda s: s.set_robot_base(T_world_robotbase)), name="arm-ik", daemon=True
        )
        t.start()
        return t

    def show_base_gizmo(self, on: bool) -> None:
        """A transform gizmo on the robot base; releasing it places the robot there (and re-solves the arm)."""
        if self._base_gizmo is not None:
            self._base_gizmo.remove()
            self._base_gizmo = None
        playback = self.studio.robot
        if not on or playback is None:
            return
        pose = matrix_to_pose7_wxyz(playback.scene.T_world_robotbase[None])[0]
        gizmo = self.server.scene.add_transform_controls(
            "/robot_base_gizmo", scale=0.3, position=tuple(pose[:3]), wxyz=tuple(pose[3:])
        )

        @gizmo.on_drag_end
        def _(_: viser.TransformControlsEvent) -> None:
            self.set_robot_base(pose7_wxyz_to_matrix(np.concatenate([gizmo.position, gizmo.wxyz])[None])[0])

        self._base_gizmo = gizmo

    def jump_next_unreachable(self) -> None:
        playback = self.studio.robot
        if playback is None:
            return
        bad = np.flatnonzero(~playback.arm.reachable)
        if len(bad):
            later = bad[bad > self.studio.frame]
            self.set_frame(int(later[0] if len(later) else bad[0]))

