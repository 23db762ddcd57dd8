"""Rerun logging of episodes: ``.rrd`` files or a live viewer (:func:`log_episode`), the blueprint kept in
``layouts/`` (:mod:`.blueprint`), MP4 stream-copy remuxing for ``AssetVideo`` (:mod:`.remux`) and the image
hook painted renders use (:func:`log_image_frames`)."""

from .blueprint import APPLICATION_ID, LAYOUT_RBL, episode_blueprint
from .remux import RemuxedVideo, RemuxError, mp4_for_rerun
from .rerun_log import LogStats, log_episode, log_image_frames

__all__ = [
    "APPLICATION_ID",
    "LAYOUT_RBL",
    "LogStats",
    "RemuxError",
    "RemuxedVideo",
    "episode_blueprint",
    "log_episode",
    "log_image_frames",
    "mp4_for_rerun",
]
