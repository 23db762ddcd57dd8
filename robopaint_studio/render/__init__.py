"""Robot rendering: the arm + DexH13 MuJoCo scene (:mod:`.robot`, arms from URDF in :mod:`.arms`, object meshes
in :mod:`.painted_mesh`), per-frame arm IK (:mod:`.arm_ik`) and the replay (:mod:`.playback`), the headless camera
renderer (:mod:`.camera`, over :mod:`.gl_context` and :mod:`.camera_maps`) and the painting that draws that scene
into an episode's :class:`~robopaint_studio.camera.Camera` s (:mod:`.preview`, :mod:`.paint`, :mod:`.background`,
:mod:`.object_colours`), occlusion and the robot base choice (:mod:`.occlusion`, :mod:`.base_choice`,
:mod:`.placement`), an episode's view set (:mod:`.views`) and rendered videos (:mod:`.episode_video`).

Names are imported on first use: ``import robopaint_studio.render.placement`` does not load MuJoCo's GL.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .arm_ik import ArmIK, ArmIKCancelled, ArmIKParams, ArmTrajectory, solve_arm_ik, solve_arm_ik_frame
    from .arms import ARMS, ArmSpec, example_robot_data_dir, pos_quat_wxyz, resolve_arm, urdf_to_spec
    from .background import (
        clean_plate,
        clean_plate_from_stream,
        hand_mask,
        masked_temporal_median,
        sample_indices,
        splat_background,
        static_rgbd,
        temporal_median,
    )
    from .base_choice import (
        BaseCandidate,
        BaseChoiceParams,
        candidate_bases,
        choose_robot_base,
        rank_robot_bases,
        workspace_centre,
    )
    from .camera import CameraRenderer, ProjectionCheck, RenderedView, check_projection, render_view
    from .camera_maps import CameraMaps, IntrinsicsKey
    from .episode_video import render_episode_video, replay_hand, replay_on_robot
    from .geom_mesh import geom_mesh, geom_poses
    from .gl_context import RenderBackendError, RenderTarget, backend_message
    from .object_colours import object_colours_from_cameras
    from .occlusion import (
        FrameOcclusion,
        OcclusionMeter,
        OcclusionReport,
        flag_frames,
        hidden_fractions,
        measure_occlusion,
        named_views,
    )
    from .paint import (
        GeomAppearance,
        geom_ids_of_bodies,
        occluded,
        paint,
        paint_mask,
        restore_geom_appearance,
        set_geom_appearance,
    )
    from .painted_mesh import MAX_TEXTURE_PX, MeshAppearance, PaintedMesh, load_painted_mesh
    from .placement import default_T_world_robotbase, episode_robot_base, estimate_table_pose
    from .playback import TABLE_SIZE, HandReplay, RobotPlayback, build_robot_scene, object_meshes
    from .preview import PAINTED_OVER_REAL, Painter
    from .robot import (
        ARM_PREFIX,
        GEOM_GROUPS,
        HAND_PREFIX,
        OBJECT_PREFIX,
        TABLE_BODY,
        UNSEEN_OBJECT_RGBA,
        WRIST_SITE,
        RobotScene,
        default_T_flange_wrist,
    )
    from .views import episode_views, find_view, has_video

#: public name -> the module of this package that defines it
_MODULE_OF: dict[str, str] = {
    "ARMS": "arms",
    "ARM_PREFIX": "robot",
    "ArmIK": "arm_ik",
    "ArmIKCancelled": "arm_ik",
    "ArmIKParams": "arm_ik",
    "ArmSpec": "arms",
    "ArmTrajectory": "arm_ik",
    "BaseCandidate": "base_choice",
    "BaseChoiceParams": "base_choice",
    "CameraMaps": "camera_maps",
    "CameraRenderer": "camera",
    "FrameOcclusion": "occlusion",
    "GEOM_GROUPS": "robot",
    "GeomAppearance": "paint",
    "HAND_PREFIX": "robot",
    "HandReplay": "playback",
    "IntrinsicsKey": "camera_maps",
    "MAX_TEXTURE_PX": "painted_mesh",
    "MeshAppearance": "painted_mesh",
    "OBJECT_PREFIX": "robot",
    "OcclusionMeter": "occlusion",
    "OcclusionReport": "occlusion",
    "PAINTED_OVER_REAL": "preview",
    "PaintedMesh": "painted_mesh",
    "Painter": "preview",
    "ProjectionCheck": "camera",
    "RenderBackendError": "gl_context",
    "RenderTarget": "gl_context",
    "RenderedView": "camera",
    "RobotPlayback": "playback",
    "RobotScene": "robot",
    "TABLE_BODY": "robot",
    "TABLE_SIZE": "playback",
    "UNSEEN_OBJECT_RGBA": "robot",
    "WRIST_SITE": "robot",
    "backend_message": "gl_context",
    "build_robot_scene": "playback",
    "candidate_bases": "base_choice",
    "check_projection": "camera",
    "choose_robot_base": "base_choice",
    "clean_plate": "background",
    "clean_plate_from_stream": "background",
    "default_T_flange_wrist": "robot",
    "default_T_world_robotbase": "placement",
    "episode_robot_base": "placement",
    "episode_views": "views",
    "estimate_table_pose": "placement",
    "example_robot_data_dir": "arms",
    "find_view": "views",
    "flag_frames": "occlusion",
    "geom_ids_of_bodies": "paint",
    "geom_mesh": "geom_mesh",
    "geom_poses": "geom_mesh",
    "hand_mask": "background",
    "has_video": "views",
    "hidden_fractions": "occlusion",
    "load_painted_mesh": "painted_mesh",
    "masked_temporal_median": "background",
    "measure_occlusion": "occlusion",
    "named_views": "occlusion",
    "object_colours_from_cameras": "object_colours",
    "object_meshes": "playback",
    "occluded": "paint",
    "paint": "paint",
    "paint_mask": "paint",
    "pos_quat_wxyz": "arms",
    "rank_robot_bases": "base_choice",
    "render_episode_video": "episode_video",
    "render_view": "camera",
    "replay_hand": "episode_video",
    "replay_on_robot": "episode_video",
    "resolve_arm": "arms",
    "restore_geom_appearance": "paint",
    "sample_indices": "background",
    "set_geom_appearance": "paint",
    "solve_arm_ik": "arm_ik",
    "solve_arm_ik_frame": "arm_ik",
    "splat_background": "background",
    "static_rgbd": "background",
    "temporal_median": "background",
    "urdf_to_spec": "arms",
    "workspace_centre": "base_choice",
}
__all__ = [
    "ARMS",
    "ARM_PREFIX",
    "ArmIK",
    "ArmIKCancelled",
    "ArmIKParams",
    "ArmSpec",
    "ArmTrajectory",
    "BaseCandidate",
    "BaseChoiceParams",
    "CameraMaps",
    "CameraRenderer",
    "FrameOcclusion",
    "GEOM_GROUPS",
    "GeomAppearance",
    "HAND_PREFIX",
    "HandReplay",
    "IntrinsicsKey",
    "MAX_TEXTURE_PX",
    "MeshAppearance",
    "OBJECT_PREFIX",
    "OcclusionMeter",
    "OcclusionReport",
    "PAINTED_OVER_REAL",
    "PaintedMesh",
    "Painter",
    "ProjectionCheck",
    "RenderBackendError",
    "RenderTarget",
    "RenderedView",
    "RobotPlayback",
    "RobotScene",
    "TABLE_BODY",
    "TABLE_SIZE",
    "UNSEEN_OBJECT_RGBA",
    "WRIST_SITE",
    "backend_message",
    "build_robot_scene",
    "candidate_bases",
    "check_projection",
    "choose_robot_base",
    "clean_plate",
    "clean_plate_from_stream",
    "default_T_flange_wrist",
    "default_T_world_robotbase",
    "episode_robot_base",
    "episode_views",
    "estimate_table_pose",
    "example_robot_data_dir",
    "find_view",
    "flag_frames",
    "geom_ids_of_bodies",
    "geom_mesh",
    "geom_poses",
    "hand_mask",
    "has_video",
    "hidden_fractions",
    "load_painted_mesh",
    "masked_temporal_median",
    "measure_occlusion",
    "named_views",
    "object_colours_from_cameras",
    "object_meshes",
    "occluded",
    "paint",
    "paint_mask",
    "pos_quat_wxyz",
    "rank_robot_bases",
    "render_episode_video",
    "render_view",
    "replay_hand",
    "replay_on_robot",
    "resolve_arm",
    "restore_geom_appearance",
    "sample_indices",
    "set_geom_appearance",
    "solve_arm_ik",
    "solve_arm_ik_frame",
    "splat_background",
    "static_rgbd",
    "temporal_median",
    "urdf_to_spec",
    "workspace_centre",
]


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{module}", __name__), name)
