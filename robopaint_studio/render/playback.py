"""An episode replayed on the robot: the retargeted DexH13 on the arm, the arm solved by IK to the
retargeted wrist at every frame, the objects at their recorded poses.

    scene    = RobotScene.build(objects=object_meshes(models), table=(T_world_table, size),
                                T_robotbase_world=M)
    playback = RobotPlayback.solve(scene, episode, solution["right"])     # arm IK over the episode
    playback.set_frame(i)                                                 # pose the MuJoCo model

Frames: everything in the DF-2 world (the robot scene's MuJoCo world is the DF-2 world; the arm base is at
``inv(M)``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import mujoco
import numpy as np

from ..episode.reader import Episode
from ..geometry import invert_transform
from .arm_ik import ArmIKParams, ArmTrajectory, solve_arm_ik
from .object_colours import object_colours_from_cameras
from .paint import set_geom_appearance
from .robot import RobotScene

if TYPE_CHECKING:
    from ..overlay.overlay_models import OverlayModels

__all__ = ["TABLE_SIZE", "HandReplay", "RobotPlayback", "build_robot_scene", "object_meshes"]

#: the robot scene's table box (x, y, thickness) in metres, its top at the table pose
TABLE_SIZE = (1.2, 0.8, 0.05)


class HandReplay(Protocol):
    """What a replay needs of a hand: DexH13 joints ``q`` (n, 16) rad and the robot wrist ``T_world_wrist``
    (n, 4, 4), metres, DF-2 world (an ``EpisodeSolution``, a DF-2R ``HandResult``, ...)."""

    @property
    def q(self) -> np.ndarray: ...

    @property
    def T_world_wrist(self) -> np.ndarray: ...


def object_meshes(models: OverlayModels) -> dict[str, Path]:
    """``{track name: mesh file}`` of an :class:`~robopaint_studio.overlay.frame_geometry.OverlayModels`."""
    return {name: Path(m.path) for name, m in models.object_meshes.items() if m is not None}


def build_robot_scene(
    models: OverlayModels,
    *,
    T_world_robotbase: np.ndarray,
    T_world_table: np.ndarray,
    arm: str | Path = "ur5",
    side: str = "right",
    hand_urdf: str | Path | None = None,
) -> RobotScene:
    """The MuJoCo robot scene of an episode: ``arm`` with the DexH13 of ``side`` (``hand_urdf``: another
    DexH13 URDF), based at ``T_world_robotbase`` (robot base -> DF-2 world), the episode's objects (meshes of
    ``models``, an ``OverlayModels``) and the table at ``T_world_table``."""
    return RobotScene.build(
        arm=arm,
        hand_side=side,
        hand_urdf=hand_urdf,
        T_robotbase_world=invert_transform(T_world_robotbase),
        objects=object_meshes(models),
        table=(T_world_table, TABLE_SIZE),
    )


@dataclass
class RobotPlayback:
    """One hand's retargeted episode on ``scene``: ``q_hand`` (n, 16) DexH13 joints, ``arm`` the IK result
    (``q`` (n, n_arm), errors, ``reachable``), ``T_world_objects`` {name: (n, 4, 4)} and ``objects_valid``
    {name: (n,)}."""

    scene: RobotScene
    q_hand: np.ndarray
    T_world_wrist: np.ndarray
    arm: ArmTrajectory
    T_world_objects: dict[str, np.ndarray]
    objects_valid: dict[str, np.ndarray]

    @classmethod
    def solve(
        cls,
        scene: RobotScene,
        episode: Episode,
        hand_solution: HandReplay,
        *,
        params: ArmIKParams | None = None,
        colour_objects: bool = True,
        should_stop: Callable[[], bool] | None = None,
    ) -> RobotPlayback:
        """Arm IK over every frame of ``hand_solution`` (an ``EpisodeSolution``: ``q`` (n, 16) and robot
        ``T_world_wrist`` (n, 4, 4)); object poses read once (n x 4 x 4 per track).

        ``colour_objects``: give the scene's objects whose mesh has no colour of its own the colour the
        episode's cameras see (:func:`~.appearance.object_colours_from_cameras`, cached per episode and
        object), so that every painter of this scene (workstation preview, ``render``, the export) paints
        them as they look. It changes ``scene.model``; a later recolour (``set_geom_appearance``) wins.
        ``should_stop``: see :func:`~.arm_ik.solve_arm_ik` (raises :class:`~.arm_ik.ArmIKCancelled`)."""
        q_hand = np.asarray(hand_solution.q, dtype=np.float64)
        T = np.asarray(hand_solution.T_world_wrist, dtype=np.float64)
        arm = solve_arm_ik(scene, T, params=params or ArmIKParams(), should_stop=should_stop)
        poses, valid = {}, {}
        for obj in episode.objects:
            if obj.name in scene.object_names:
                poses[obj.name], valid[obj.name] = obj.pose_and_valid(slice(None))
        if colour_objects:
            unseen = [n for n in scene.objects_without_appearance if n in poses]
            for name, rgb in object_colours_from_cameras(episode, scene, unseen, poses, valid).items():
                set_geom_appearance(scene.model, sorted(scene.object_geom_ids[name]), rgba=(*rgb, 1.0))
        return cls(scene, q_hand, T, arm, poses, valid)

    def with_own_data(self) -> RobotPlayback:
        """The same replay on a fresh ``MjData`` of the same model, for posing in another thread (or process)
        while this one's scene is posed elsewhere."""
        return replace(self, scene=replace(self.scene, data=mujoco.MjData(self.scene.model)))

    @property
    def n_frames(self) -> int:
        return len(self.q_hand)

    def set_frame(self, i: int) -> None:
        """Pose the scene's model at frame ``i`` (an invalid object pose keeps the object where it was)."""
        objects = {n: T[i] for n, T in self.T_world_objects.items() if self.objects_valid[n][i]}
        self.scene.set_state(q_arm=self.arm.q[i], q_hand=self.q_hand[i], T_world_objects=objects)
