"""The studio's robot: where it stands (the sidecar's placement or a default chosen to hide the least), its
MuJoCo scene, the arm IK over the solved episode and how much the arm hides in the cameras shown."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ...episode import estimate_table_pose
from ...render.arm_ik import ArmIKCancelled
from ...render.arms import ARMS
from ...render.base_choice import choose_robot_base
from ...render.occlusion import OcclusionReport, measure_occlusion
from ...render.playback import RobotPlayback, build_robot_scene
from ...render.robot import RobotScene
from .core import StudioCore

__all__ = ["StudioRobot"]


class StudioRobot(StudioCore):
    """The arm carrying the DexH13 over the open episode (emits ``robot`` and ``occlusion``)."""

    def robot_side(self) -> str:
        ep = self._require()
        return "right" if "right" in ep.session.sides else ep.session.sides[0]

    def T_world_robotbase(self, hand: Any = None) -> np.ndarray:
        """Where the robot stands: the sidecar's placement, else the default chosen (once per episode) so that
        the arm hides the least of the hand and objects in the cameras shown (``hand``: the replayed hand, for
        that choice)."""
        ep = self._require()
        if ep.sidecar.T_world_robotbase is not None:
            return np.asarray(ep.sidecar.T_world_robotbase)
        if ep.default_base is None:
            views = [c for c in self.cameras() if c.name in self.cameras_shown[:2]]
            hand_urdf = ep.session.hand_urdfs.get(self.robot_side())
            ep.default_base = choose_robot_base(
                ep.episode, self.robot_side(), self.table_pose(), views, hand=hand, models=ep.models, arm=self.arm,
                hand_urdf=None if hand_urdf in (None, "bundled") else hand_urdf,
            )  # fmt: skip
        return ep.default_base

    def table_pose(self) -> np.ndarray:
        ep = self._require()
        if ep.table is None:
            ep.table = estimate_table_pose(ep.episode)
        return ep.table

    def robot_scene(self, T_world_robotbase: np.ndarray) -> RobotScene:
        """The MuJoCo robot scene (arm + DexH13 + objects + table) for this base placement (cached)."""
        ep = self._require()
        key = (ep.relative, str(self.arm), self.robot_side(), np.round(T_world_robotbase, 9).tobytes())
        scene = self._robot_scenes.get(key)
        if scene is None:
            hand = ep.session.hand_urdfs.get(self.robot_side())
            scene = build_robot_scene(
                ep.models, T_world_robotbase=T_world_robotbase, T_world_table=self.table_pose(), arm=self.arm,
                side=self.robot_side(), hand_urdf=None if hand in (None, "bundled") else hand,
            )  # fmt: skip
            self._robot_scenes = {key: scene}  # one at a time: a model holds its meshes
        return scene

    def solve_robot(
        self, solution: dict[str, Any] | None = None, *, should_stop: Callable[[], bool] | None = None
    ) -> RobotPlayback | None:
        """Arm IK over the episode for the complete solution of the current parameters (default: the cached
        one); emits ``robot``. None when the episode is not solved yet, or ``should_stop`` said so (new
        parameters came)."""
        ep = self._require()
        solution = solution if solution is not None else ep.session.cached(self.params)
        side = self.robot_side()
        if not solution or side not in solution:
            return None
        scene = self.robot_scene(self.T_world_robotbase(solution[side]))
        try:
            playback = RobotPlayback.solve(scene, ep.episode, solution[side], should_stop=should_stop)
        except ArmIKCancelled:
            return None
        if should_stop is not None and should_stop():
            return None
        with self._lock:
            if self.current is not ep:
                return None
            self.robot = playback
        self._emit("robot", playback)
        self.measure_occlusion(playback)
        return playback

    def measure_occlusion(self, playback: RobotPlayback | None = None, *, stride: int = 3) -> OcclusionReport | None:
        """How much the arm hides the hand and objects in the cameras shown, every ``stride``-th frame (its own
        MuJoCo renderer: safe beside the painter); emits ``occlusion``."""
        ep = self._require()
        playback = playback if playback is not None else self.robot
        views = [c for c in self.cameras() if c.name in self.cameras_shown]
        if playback is None or not views:
            return None
        report = measure_occlusion(playback.with_own_data(), views, stride=stride)
        with self._lock:
            if self.current is not ep or self.robot is not playback:
                return None
            self.occlusion = report
        self._emit("occlusion", report)
        return report

    def set_robot_base(self, T_world_robotbase: np.ndarray | None) -> RobotPlayback | None:
        """Place the robot (None: the default placement), saved in the sidecar; the arm is re-solved."""
        ep = self._require()
        self._writable()
        with self._lock:
            ep.sidecar.set_robot_base(T_world_robotbase)
            ep.sidecar.save()
        return self.solve_robot()

    def set_arm(self, arm: str) -> RobotPlayback | None:
        """Use the bundled arm named ``arm`` (a name in :data:`~..render.robot.ARMS`: a page chooses among
        those; a path from a client is never opened)."""
        if arm not in ARMS:
            raise ValueError(f"arm {str(arm)[:80]!r} is not one of the arms offered: {', '.join(ARMS)}")
        with self._lock:
            self.arm = arm
            if self.current is not None:
                self.current.default_base = None  # chosen for the arm's reach: choose again for this one
        return self.solve_robot()
