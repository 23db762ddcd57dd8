"""The synthetic sample episode: a camera rig (:mod:`.rig`), the choreography (:mod:`.script`, with its designed
grasp in :mod:`.grasp`), the MuJoCo scene that films it (:mod:`.render`, with the ArUco markers on its table in
:mod:`.aruco`), a splat of its room made on request (:mod:`.room_splat`), glove tactile (:mod:`.tactile`) and the
DF-2 writer of the whole (:mod:`.generate`).

Names are imported on first use (rendering loads MuJoCo's GL).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy_exports import lazy_getattr

if TYPE_CHECKING:
    from .aruco import (
        ARUCO_CENTERS_ROOM,
        ARUCO_DICTIONARY,
        ARUCO_SIDE,
        aruco_corners_room,
        aruco_corners_world,
        aruco_scene_xml,
        ensure_aruco_texture,
    )
    from .generate import AUDIO_RATE, GROUND_TRUTH_GROUP, INSTRUCTION, OBS_FPS, RGB_FPS, SampleOptions, generate_sample
    from .grasp import GRASP_SQUEEZE, OPEN_CLEARANCE, design_grasp
    from .render import (
        FOREARM,
        GLOVE_DIR,
        MARKER_RADIUS,
        MARKERS,
        SCENE_DIR,
        SceneRenderer,
        ensure_scene_textures,
        make_renderer,
    )
    from .rig import TABLE_SIZE, TABLE_TOP_Z, WORKSPACE_CENTER_ROOM, CameraSpec, RgbdSpec, Rig, make_rig
    from .room_splat import RoomSplatOptions, make_room_splat, room_splat_similarity, write_room_splat
    from .script import OBJECTS_DIR, STANDOFF, ObjectSpec, SampleScript, SceneState, sample_objects
    from .tactile import CONTACT_THRESHOLD, DEFAULT_STUCK, glove_tactile, stuck_values

#: public name -> the module of this package that defines it
_MODULE_OF: dict[str, str] = {
    "ARUCO_CENTERS_ROOM": ".aruco",
    "ARUCO_DICTIONARY": ".aruco",
    "ARUCO_SIDE": ".aruco",
    "aruco_corners_room": ".aruco",
    "aruco_corners_world": ".aruco",
    "aruco_scene_xml": ".aruco",
    "ensure_aruco_texture": ".aruco",
    "RoomSplatOptions": ".room_splat",
    "make_room_splat": ".room_splat",
    "room_splat_similarity": ".room_splat",
    "write_room_splat": ".room_splat",
    "AUDIO_RATE": ".generate",
    "CONTACT_THRESHOLD": ".tactile",
    "CameraSpec": ".rig",
    "DEFAULT_STUCK": ".tactile",
    "FOREARM": ".render",
    "GLOVE_DIR": ".render",
    "GRASP_SQUEEZE": ".grasp",
    "GROUND_TRUTH_GROUP": ".generate",
    "INSTRUCTION": ".generate",
    "MARKERS": ".render",
    "MARKER_RADIUS": ".render",
    "OBJECTS_DIR": ".script",
    "OBS_FPS": ".generate",
    "OPEN_CLEARANCE": ".grasp",
    "ObjectSpec": ".script",
    "RGB_FPS": ".generate",
    "RgbdSpec": ".rig",
    "Rig": ".rig",
    "SCENE_DIR": ".render",
    "STANDOFF": ".script",
    "SampleOptions": ".generate",
    "SampleScript": ".script",
    "SceneRenderer": ".render",
    "SceneState": ".script",
    "TABLE_SIZE": ".rig",
    "TABLE_TOP_Z": ".rig",
    "WORKSPACE_CENTER_ROOM": ".rig",
    "design_grasp": ".grasp",
    "ensure_scene_textures": ".render",
    "generate_sample": ".generate",
    "glove_tactile": ".tactile",
    "make_renderer": ".render",
    "make_rig": ".rig",
    "sample_objects": ".script",
    "stuck_values": ".tactile",
}
__all__ = [
    "ARUCO_CENTERS_ROOM",
    "ARUCO_DICTIONARY",
    "ARUCO_SIDE",
    "aruco_corners_room",
    "aruco_corners_world",
    "aruco_scene_xml",
    "ensure_aruco_texture",
    "RoomSplatOptions",
    "make_room_splat",
    "room_splat_similarity",
    "write_room_splat",
    "AUDIO_RATE",
    "CONTACT_THRESHOLD",
    "CameraSpec",
    "DEFAULT_STUCK",
    "FOREARM",
    "GLOVE_DIR",
    "GRASP_SQUEEZE",
    "GROUND_TRUTH_GROUP",
    "INSTRUCTION",
    "MARKERS",
    "MARKER_RADIUS",
    "OBJECTS_DIR",
    "OBS_FPS",
    "OPEN_CLEARANCE",
    "ObjectSpec",
    "RGB_FPS",
    "RgbdSpec",
    "Rig",
    "SCENE_DIR",
    "STANDOFF",
    "SampleOptions",
    "SampleScript",
    "SceneRenderer",
    "SceneState",
    "TABLE_SIZE",
    "TABLE_TOP_Z",
    "WORKSPACE_CENTER_ROOM",
    "design_grasp",
    "ensure_scene_textures",
    "generate_sample",
    "glove_tactile",
    "make_renderer",
    "make_rig",
    "sample_objects",
    "stuck_values",
]


__getattr__ = lazy_getattr(__name__, _MODULE_OF)
