"""LeRobot dataset export (v3.0 default, v2.1 for openpi) written with pyarrow + PyAV, resumable, and the
``export`` command's run over a folder's reviewed episodes (LeRobot and / or DF-2R).

The parts: :mod:`.plan` (what an export will write: :func:`plan_export`), :mod:`.preflight` (the outputs checked
before any work), :mod:`.run` (:func:`export_episodes`: the episodes one by one, the report),
:mod:`.shard_export` (each episode into its shard, :mod:`.episode_shards`, then the shards packed: the path
``batch`` takes too), :mod:`.occlusion`
(how much the arm hides), :mod:`.lerobot_episode` and :mod:`.df2r` (the steps of each format), :mod:`.finite`
(non-finite frames), :mod:`.outputs` (write failures), :mod:`.workers` (the view workers), :mod:`.episode` (a
replayed episode as the writer's input, the image fit). The LeRobot writer and the on-disk layouts:
:mod:`robopaint_studio.export.lerobot`; the state / action layout: :mod:`.features`; the normalisation
statistics: :mod:`.stats`; the resume manifest: :mod:`.manifest`.

Names are imported on first use, so a worker process that needs one module (the writer's video encoder, the
view painter) does not import the whole export (retargeting, rendering).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy_exports import lazy_getattr, module_of_names

if TYPE_CHECKING:
    from .df2r import df2r_params_hash, review_record_json
    from .episode import (
        FITS,
        Fit,
        PaintedFrames,
        check_fit,
        episode_data_from_playback,
        fit_frame,
        nominal_fps,
        prepare_view,
        render_width,
    )
    from .features import (
        HAND_DIM,
        ROTATION_INFO,
        SIDE_ORDER,
        HandArrays,
        hand_names,
        hand_state,
        state_action,
        state_names,
    )
    from .finite import BadFrames, BadFramesError, bad_rows, find_bad_frames, frame_runs
    from .lerobot import CODEBASE_VERSIONS, DatasetLayout, EpisodeData, ExportResult, LeRobotWriter, encode_view
    from .lerobot_episode import add_lerobot_episode, replay_on_arm, with_replay_bad_frames
    from .manifest import MANIFEST_NAME, Manifest, ManifestEntry, content_hash
    from .occlusion import OCCLUSION_STRIDE, OccludedEpisode, occlusion_record, occlusion_warnings
    from .outputs import (
        WRITE_ERRNOS,
        OutputError,
        check_file_target,
        check_folder,
        check_space,
        df2r_is_ours,
        estimate_df2r_bytes,
        write_df2r_isolated,
        write_failure,
        writing,
    )
    from .plan import PARAMS_SOURCES, ExportPlan, ParamsSource, PlannedEpisode, SkippedInput, plan_export, select_views
    from .preflight import Format, check_outputs
    from .run import ExportReport, Progress, export_episodes
    from .workers import view_pool

#: the names of each module
_NAMES_BY_MODULE: dict[str, tuple[str, ...]] = {
    ".df2r": ("df2r_params_hash", "review_record_json"),
    ".episode": (
        "FITS",
        "Fit",
        "PaintedFrames",
        "check_fit",
        "episode_data_from_playback",
        "fit_frame",
        "nominal_fps",
        "prepare_view",
        "render_width",
    ),
    ".features": (
        "HAND_DIM",
        "ROTATION_INFO",
        "SIDE_ORDER",
        "HandArrays",
        "hand_names",
        "hand_state",
        "state_action",
        "state_names",
    ),
    ".finite": ("BadFrames", "BadFramesError", "bad_rows", "find_bad_frames", "frame_runs"),
    ".lerobot": ("CODEBASE_VERSIONS", "DatasetLayout", "EpisodeData", "ExportResult", "LeRobotWriter", "encode_view"),
    ".lerobot_episode": ("add_lerobot_episode", "replay_on_arm", "with_replay_bad_frames"),
    ".manifest": ("MANIFEST_NAME", "Manifest", "ManifestEntry", "content_hash"),
    ".occlusion": ("OCCLUSION_STRIDE", "OccludedEpisode", "occlusion_record", "occlusion_warnings"),
    ".outputs": (
        "WRITE_ERRNOS",
        "OutputError",
        "check_file_target",
        "check_folder",
        "check_space",
        "df2r_is_ours",
        "estimate_df2r_bytes",
        "write_df2r_isolated",
        "write_failure",
        "writing",
    ),
    ".plan": (
        "PARAMS_SOURCES",
        "ExportPlan",
        "ParamsSource",
        "PlannedEpisode",
        "SkippedInput",
        "plan_export",
        "select_views",
    ),
    ".preflight": ("Format", "check_outputs"),
    ".run": ("ExportReport", "Progress", "export_episodes"),
    ".workers": ("view_pool",),
}
_MODULES = module_of_names(_NAMES_BY_MODULE)

__all__ = [
    "CODEBASE_VERSIONS",
    "FITS",
    "HAND_DIM",
    "MANIFEST_NAME",
    "OCCLUSION_STRIDE",
    "PARAMS_SOURCES",
    "ROTATION_INFO",
    "SIDE_ORDER",
    "WRITE_ERRNOS",
    "BadFrames",
    "BadFramesError",
    "DatasetLayout",
    "EpisodeData",
    "ExportPlan",
    "ExportReport",
    "ExportResult",
    "Fit",
    "Format",
    "HandArrays",
    "LeRobotWriter",
    "Manifest",
    "ManifestEntry",
    "OccludedEpisode",
    "OutputError",
    "PaintedFrames",
    "ParamsSource",
    "PlannedEpisode",
    "Progress",
    "SkippedInput",
    "add_lerobot_episode",
    "bad_rows",
    "check_file_target",
    "check_fit",
    "check_folder",
    "check_outputs",
    "check_space",
    "content_hash",
    "df2r_is_ours",
    "df2r_params_hash",
    "encode_view",
    "episode_data_from_playback",
    "estimate_df2r_bytes",
    "export_episodes",
    "find_bad_frames",
    "fit_frame",
    "frame_runs",
    "hand_names",
    "hand_state",
    "nominal_fps",
    "occlusion_record",
    "occlusion_warnings",
    "plan_export",
    "prepare_view",
    "render_width",
    "replay_on_arm",
    "review_record_json",
    "select_views",
    "state_action",
    "state_names",
    "view_pool",
    "with_replay_bad_frames",
    "write_df2r_isolated",
    "write_failure",
    "writing",
]


__getattr__ = lazy_getattr(__name__, _MODULES)
