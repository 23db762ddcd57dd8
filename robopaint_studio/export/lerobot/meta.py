"""A LeRobot dataset's ``meta/`` files, rebuilt from the manifest and the per-episode records after every
episode (each file atomically): ``info.json`` and ``stats.json`` in both versions; v3.0 ``tasks.parquet`` and
``episodes/chunk-000/file-000.parquet`` (the episodes table: where each episode's files are, its index span and
statistics); v2.1 ``tasks.jsonl``, ``episodes.jsonl`` and ``episodes_stats.jsonl``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from robopaint_studio.atomic import atomic_path, atomic_write_text

from .. import stats as st
from ..manifest import Manifest
from .layout import DATA_FILES_SIZE_IN_MB, PATHS, VIDEO_FILES_SIZE_IN_MB, DatasetLayout, EpisodePlacement
from .schema import fps_value

__all__ = ["dataset_json", "write_episodes_parquet", "write_meta", "write_tasks_parquet"]


def dataset_json(obj: Any) -> str:
    """``obj`` as the dataset's JSON files are written: indented, UTF-8, strict."""
    # strict JSON: a NaN that got this far is an error, not a file other readers reject
    return json.dumps(obj, indent=4, ensure_ascii=False, allow_nan=False) + "\n"


def write_meta(
    root: Path,
    manifest: Manifest,
    records: list[dict[str, Any]],
    tasks: list[str],
    *,
    layout: DatasetLayout,
    robot_type: str,
    fps: float,
    placements: list[EpisodePlacement] | None = None,
    data_files_size_in_mb: float = DATA_FILES_SIZE_IN_MB,
    video_files_size_in_mb: float = VIDEO_FILES_SIZE_IN_MB,
) -> None:
    """Rebuild ``root/meta/`` from the ``manifest`` and the per-episode ``records`` (in its order), with the
    dataset's ``tasks`` (in task-index order), each file atomically. v3.0: ``placements`` (one per record) say
    where each episode's data and video frames are (default: files of its own, as the writer writes them); the
    file size limits are written to ``info.json``."""
    entries = manifest.entries
    features: dict[str, Any] = manifest.settings["features"]
    video_keys = [k for k, f in features.items() if f["dtype"] == "video"]
    n_ep, n_frames = len(entries), sum(e.n_frames for e in entries)
    info: dict[str, Any] = {
        "codebase_version": layout.version,
        "robot_type": robot_type,
        "total_episodes": n_ep,
        "total_frames": n_frames,
        "total_tasks": len(tasks),
    }
    if layout.version == "v2.1":
        info["total_videos"] = n_ep * len(video_keys)
        info["total_chunks"] = (n_ep - 1) // layout.chunks_size + 1 if n_ep else 0
    info["chunks_size"] = layout.chunks_size
    if layout.version == "v3.0":
        info["data_files_size_in_mb"] = fps_value(data_files_size_in_mb)  # whole MiB as an int, as LeRobot
        info["video_files_size_in_mb"] = fps_value(video_files_size_in_mb)
    info.update(
        fps=fps_value(fps),
        splits={"train": f"0:{n_ep}"},
        data_path=PATHS[layout.version]["data"],
        video_path=PATHS[layout.version]["video"] if video_keys else None,
        features=features,
    )
    meta = root / "meta"
    per_ep = [st.from_json(r["stats"]) for r in records]
    try:
        stats = dataset_json(st.to_json(st.aggregate_stats(per_ep)))
    except ValueError as exc:  # an episode recorded by an older version with non-finite values
        raise ValueError(f"{root}: {exc}: an episode's record holds non-finite statistics; export into a "
                         "new folder") from None  # fmt: skip
    atomic_write_text(meta / "stats.json", stats)
    if layout.version == "v2.1":
        atomic_write_text(
            meta / "tasks.jsonl",
            "".join(json.dumps({"task_index": i, "task": t}) + "\n" for i, t in enumerate(tasks)),
        )
        atomic_write_text(
            meta / "episodes.jsonl",
            "".join(
                json.dumps({"episode_index": r["episode_index"], "tasks": r["tasks"], "length": r["length"]}) + "\n"
                for r in records
            ),
        )
        atomic_write_text(
            meta / "episodes_stats.jsonl",
            "".join(json.dumps({"episode_index": r["episode_index"], "stats": r["stats"]}) + "\n" for r in records),
        )
    else:
        write_tasks_parquet(meta / "tasks.parquet", tasks)
        episodes = meta / "episodes/chunk-000/file-000.parquet"
        write_episodes_parquet(episodes, records, video_keys, layout=layout, fps=fps, placements=placements)
    atomic_write_text(meta / "info.json", dataset_json(info))


def write_tasks_parquet(path: Path, tasks: list[str]) -> None:
    """``tasks.parquet`` as pandas writes ``DataFrame({"task_index": ...}, index=Index(tasks, name="task"))``:
    LeRobot reads it with ``pd.read_parquet`` and looks tasks up by index."""
    table = pa.table(
        {"task_index": pa.array(range(len(tasks)), type=pa.int64()), "task": pa.array(tasks, type=pa.string())}
    )
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": "task",
                "field_name": "task",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    table = table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def write_episodes_parquet(
    path: Path,
    records: list[dict[str, Any]],
    video_keys: list[str],
    *,
    layout: DatasetLayout,
    fps: float,
    placements: list[EpisodePlacement] | None = None,
) -> None:
    """v3.0's ``meta/episodes`` table: per episode its tasks, length, data and video files (chunk and file
    index, time span: ``placements``, default files of its own), its frames' global index span and its
    statistics (``stats/<feature>/<stat>``)."""
    if placements is not None and len(placements) != len(records):
        raise ValueError(f"{path}: {len(placements)} placements for {len(records)} episodes")
    rows: list[dict[str, Any]] = []
    start = 0
    for i, r in enumerate(records):
        ep, n = int(r["episode_index"]), int(r["length"])
        where = (placements[i] if placements is not None
                 else layout.own_files_placement(ep, n, fps=fps, video_keys=video_keys))  # fmt: skip
        row: dict[str, Any] = {
            "episode_index": ep,
            "tasks": r["tasks"],
            "length": n,
            "data/chunk_index": where.data[0],
            "data/file_index": where.data[1],
            "dataset_from_index": start,
            "dataset_to_index": start + n,
        }
        for k in video_keys:
            span = where.videos[k]
            row[f"videos/{k}/chunk_index"] = span.chunk_index
            row[f"videos/{k}/file_index"] = span.file_index
            row[f"videos/{k}/from_timestamp"] = span.from_timestamp
            row[f"videos/{k}/to_timestamp"] = span.to_timestamp
        for feat, s in r["stats"].items():
            for name, v in s.items():
                row[f"stats/{feat}/{name}"] = v if isinstance(v, list) else [v]
        row["meta/episodes/chunk_index"] = 0
        row["meta/episodes/file_index"] = 0
        rows.append(row)
        start += n
    table = pa.Table.from_pylist(rows)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
