"""Write LeRobot datasets (v3.0 by default, v2.1 for openpi) with pyarrow + PyAV, one episode at a time, resumably.

The parts: :mod:`.writer` (:class:`LeRobotWriter`: staging, resume, the manifest), :mod:`.layout` (where the
files go), :mod:`.schema` (the ``features``), :mod:`.data` (the frame table), :mod:`.video` (the MP4s),
:mod:`.meta` (the ``meta/`` files), :mod:`.episode_data` (:class:`EpisodeData`, what the writer takes);
:mod:`.pack` (:func:`pack_datasets`: shards merged into one dataset, v3.0 packed by size: :mod:`.shards`,
:mod:`.pack_data`, :mod:`.file_packing`, :mod:`.mp4_concat`, :mod:`.folder_swap`).

On-disk layouts (``K`` = ``observation.images.<view>``; one data file and one video file per episode in both)::

    v3.0                                              v2.1
    meta/info.json                                    meta/info.json
    meta/stats.json                                   meta/stats.json
    meta/tasks.parquet        (task_index; index task) meta/tasks.jsonl          {task_index, task}
    meta/episodes/chunk-000/file-000.parquet          meta/episodes.jsonl       {episode_index, tasks, length}
                                                      meta/episodes_stats.jsonl {episode_index, stats}
    data/chunk-CCC/file-FFF.parquet                   data/chunk-CCC/episode_EEEEEE.parquet
    videos/K/chunk-CCC/file-FFF.mp4                   videos/chunk-CCC/K/episode_EEEEEE.mp4
    manifest.json, .export/episodes/episode_EEEEEE.json (this exporter's resume state)

v3.0 packs episodes into files by size; it also allows one episode per file, which is what this writer does:
episode ``e`` lives in ``chunk = e // chunks_size``, ``file = e % chunks_size`` (LeRobot's own
``update_chunk_file_indices`` sequence), and the episodes table points at it (``data/chunk_index``,
``data/file_index``, ``videos/K/chunk_index``, ``videos/K/file_index``, ``videos/K/from_timestamp`` = 0,
``videos/K/to_timestamp`` = length / fps, ``dataset_from_index`` / ``dataset_to_index``, ``stats/<feature>/<stat>``).
Per-episode files make every episode an independent unit: it is staged under ``.export/staging``, moved into place
when complete, then committed to ``manifest.json`` (atomic); the ``meta/`` files are rebuilt (atomically, each)
from the manifest after every episode. Opening a writer removes the staging folder and any episode file whose
index is not in the manifest, so a killed export never leaves a partial episode visible and a re-run resumes
where it stopped (skipping episodes whose source and export hash match), ending byte-identical to an uninterrupted
run.

Frame columns (parquet): ``observation.state``, ``action``, optional ``observation.tactile`` (each
``fixed_size_list<float32>[d]``, as HF ``datasets`` stores ``Sequence(length=d)``), ``timestamp``
(float32 s = frame_index / fps), ``frame_index``,
``episode_index``, ``index`` (global), ``task_index`` (int64). Videos: H.264 MP4, yuv420p, the dataset fps,
closed GOPs of ``gop`` frames (:class:`~robopaint_studio.video.encode.VideoEncoder`). See
:mod:`robopaint_studio.export.features` for the state / action layout and rotation convention.
"""

from __future__ import annotations

from .data import fixed_size_list, refuse_non_finite, write_frames
from .episode_data import EpisodeData
from .layout import (
    CODEBASE_VERSIONS,
    DATA_FILES_SIZE_IN_MB,
    DEFAULT_CHUNK_SIZE,
    PATHS,
    VIDEO_FILES_SIZE_IN_MB,
    DatasetLayout,
    EpisodePlacement,
    Version,
    VideoSpan,
    check_codebase_version,
    next_chunk_file,
)
from .meta import dataset_json, write_episodes_parquet, write_meta, write_tasks_parquet
from .mp4_concat import VideoConcatError, concat_mp4
from .pack import PACK_RECORD, PackOutputError, PackReport, pack_datasets
from .schema import ACTION_INFO, DEFAULT_FEATURES, STATE_INFO, dataset_features, fps_value
from .shards import ShardError
from .video import encode_view, views_executor
from .writer import ExportResult, LeRobotWriter

__all__ = [
    "ACTION_INFO",
    "CODEBASE_VERSIONS",
    "DATA_FILES_SIZE_IN_MB",
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_FEATURES",
    "PATHS",
    "STATE_INFO",
    "VIDEO_FILES_SIZE_IN_MB",
    "DatasetLayout",
    "EpisodeData",
    "EpisodePlacement",
    "ExportResult",
    "LeRobotWriter",
    "PACK_RECORD",
    "PackOutputError",
    "PackReport",
    "ShardError",
    "Version",
    "VideoConcatError",
    "VideoSpan",
    "check_codebase_version",
    "concat_mp4",
    "next_chunk_file",
    "pack_datasets",
    "refuse_non_finite",
    "dataset_features",
    "dataset_json",
    "encode_view",
    "fixed_size_list",
    "fps_value",
    "views_executor",
    "write_episodes_parquet",
    "write_frames",
    "write_meta",
    "write_tasks_parquet",
]
