"""Rerun logging of episodes: ``.rrd`` files or a live viewer (:func:`log_episode`), the blueprint kept in
``layouts/`` (:mod:`.blueprint`), MP4 stream-copy remuxing for ``AssetVideo`` (:mod:`.remux`, with the HEVC
display order of :mod:`.hevc_poc` and the sync samples of :mod:`.hevc_sync`), re-encoding for viewers
without HEVC (:mod:`.transcode`) and the image hook painted renders use (:func:`log_image_frames`).

Modules, by what they log: :mod:`.rerun_log` the episode (the recording, its sinks and the per-chunk loop),
:mod:`.cameras` cameras and their video, :mod:`.hands` posed hand models and their 2D overlays,
:mod:`.retargeting` the DexH13 solution's series, :mod:`.robot` the arm scene and painted renders,
:mod:`.images` JPEG frames; ``_columns`` is the timeline / ``send_columns`` plumbing they share.
"""

from .blueprint import APPLICATION_ID, DEFAULT_RIG_CAMERAS, LAYOUT_RBL, camera_entity, episode_blueprint
from .hevc_poc import HevcPocParser, hevc_display_order
from .hevc_sync import HevcSyncPlan, hevc_sync_plan, hevc_vcl_types
from .images import log_image_frames
from .remux import RemuxedVideo, RemuxError, mp4_for_rerun
from .rerun_log import CameraProgressFn, LogStats, ProgressFn, log_episode
from .retargeting import SolutionArg
from .transcode import DEFAULT_VIDEO_MODE, VIDEO_MODES, TranscodeProgress, VideoMode, transcode_for_rerun

__all__ = [
    "APPLICATION_ID",
    "DEFAULT_VIDEO_MODE",
    "VIDEO_MODES",
    "CameraProgressFn",
    "DEFAULT_RIG_CAMERAS",
    "LAYOUT_RBL",
    "HevcPocParser",
    "HevcSyncPlan",
    "LogStats",
    "ProgressFn",
    "RemuxError",
    "RemuxedVideo",
    "SolutionArg",
    "TranscodeProgress",
    "VideoMode",
    "camera_entity",
    "episode_blueprint",
    "hevc_display_order",
    "hevc_sync_plan",
    "hevc_vcl_types",
    "log_episode",
    "log_image_frames",
    "mp4_for_rerun",
    "transcode_for_rerun",
]
