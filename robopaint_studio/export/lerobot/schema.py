"""A LeRobot dataset's ``features`` (``meta/info.json``): the state, action, tactile and video columns with their
names, shapes and what they hold, then LeRobot's default index columns.

See :mod:`robopaint_studio.export.features` for the state / action layout and rotation convention.
"""

from __future__ import annotations

from typing import Any

from ..features import ROTATION_INFO, state_names
from .episode_data import EpisodeData

__all__ = ["ACTION_INFO", "DEFAULT_FEATURES", "STATE_INFO", "dataset_features", "fps_value"]

DEFAULT_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
STATE_INFO = (
    "per hand, right first then left: wrist position (3, m) and wrist rotation (3, axis-angle rotation vector, rad)"
    " of T_robotbase_wrist = T_robotbase_world @ T_world_wrist, then DexH13 joints (16, rad); then arm joints (rad)"
)
ACTION_INFO = "a = [pos(3), rot(3), j_dex(16)] per hand (right first) = the next frame's hand state; last repeats"


def fps_value(fps: float) -> int | float:
    """``fps`` as JSON writes it: an int when it is whole."""
    return int(fps) if float(fps).is_integer() else float(fps)


def dataset_features(
    data: EpisodeData, image_sizes: dict[str, tuple[int, int]], *, codec: str, fps: float
) -> dict[str, Any]:
    """The features of a dataset of episodes like ``data``, whose views were encoded with ``codec`` at ``fps``
    to ``image_sizes`` ({view: (H, W)} px)."""
    sides = [s for s in ("right", "left") if s in data.hands]
    s_names, a_names = state_names(sides, tuple(data.arm_joint_names) if data.arm_q is not None else ())
    feats: dict[str, Any] = {
        "observation.state": {
            "dtype": "float32",
            "shape": [len(s_names)],
            "names": s_names,
            "info": {"layout": STATE_INFO, "rotation": ROTATION_INFO, "units": "m, rad"},
        },
        "action": {
            "dtype": "float32",
            "shape": [len(a_names)],
            "names": a_names,
            "info": {"layout": ACTION_INFO, "rotation": ROTATION_INFO, "units": "m, rad"},
        },
    }
    if data.tactile is not None:
        feats["observation.tactile"] = {
            "dtype": "float32",
            "shape": [len(data.tactile_names)],
            "names": list(data.tactile_names),
            "info": {"unit": data.tactile_unit},
        }
    for view, (h, w) in image_sizes.items():
        feats[f"observation.images.{view}"] = {
            "dtype": "video",
            "shape": [h, w, 3],
            "names": ["height", "width", "channels"],
            "info": {
                "video.height": h,
                "video.width": w,
                "video.codec": codec,
                "video.pix_fmt": "yuv420p",
                "video.is_depth_map": False,
                "video.fps": fps_value(fps),
                "video.channels": 3,
                "has_audio": False,
            },
        }
    feats.update(DEFAULT_FEATURES)
    return feats
