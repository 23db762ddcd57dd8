"""Shards merged into one dataset: the aggregate step after workers each wrote a small dataset (a *shard*) with
:class:`~.writer.LeRobotWriter`, as LeRobot's ``aggregate_datasets`` merges datasets.

v3.0: episodes packed into ``data/chunk-XXX/file-YYY.parquet`` up to ``data_files_size_in_mb`` and, per video
key, into ``videos/<key>/chunk-XXX/file-YYY.mp4`` up to ``video_files_size_in_mb`` (LeRobot's size rule,
:mod:`.file_packing`; the MP4s joined by remuxing, :mod:`.mp4_concat`); the episodes table points at each
episode's file and time span. v2.1 has one file per episode by design: its episodes are renumbered, not packed.
Both: ``episode_index`` renumbered 0..N-1 in shard order, ``index`` global and contiguous, ``task_index``
remapped to the union of the shards' tasks (in order of first appearance), each episode's statistics of those
three columns recomputed (so ``meta/`` equals that of one export of the same episodes), ``meta/`` written by
:mod:`.meta`. The exporter's own records stay: ``manifest.json`` (the shards' entries renumbered; v3.0: their
``files`` are the packed files holding them and ``content_hash`` the hash of the episode as its shard holds it;
``settings["packed"]`` says it is packed, so :class:`~.writer.LeRobotWriter` does not append to it), the
per-episode records, and ``.export/pack.json`` (which shards, sources and export hashes).

The same shards in the same order give byte-identical ``data/`` and ``meta/`` wherever the shards are and
whenever it runs (nothing in them names a path or a time); videos are identical in content. ``out`` is replaced
as a whole (:mod:`.folder_swap`): a pack that fails or is killed leaves the previous ``out`` (or none).
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from robopaint_studio.atomic import atomic_write_text
from robopaint_studio.errors import RobopaintError

from .. import stats as st
from ..manifest import MANIFEST_NAME, Manifest, ManifestEntry, content_hash
from .file_packing import MIB, FilePacker
from .folder_swap import replaced_folder
from .layout import (
    DATA_FILES_SIZE_IN_MB,
    PATHS,
    VIDEO_FILES_SIZE_IN_MB,
    DatasetLayout,
    EpisodePlacement,
    VideoSpan,
)
from .meta import dataset_json, write_meta
from .mp4_concat import concat_mp4
from .pack_data import PackedDataWriter, parquet_size_mb, renumbered_episode
from .shards import PACKED_SETTING, Shard, ShardError, load_shards

__all__ = ["PACK_RECORD", "PackOutputError", "PackReport", "pack_datasets"]

#: the record of a pack, relative to the merged dataset's root
PACK_RECORD = ".export/pack.json"


class PackOutputError(RobopaintError):
    """The merged dataset's folder cannot be (re)placed: it is a shard, or holds something this exporter did not
    write (replacing it would delete it)."""


@dataclass(frozen=True)
class PackReport:
    """What :func:`pack_datasets` wrote."""

    #: episodes in the merged dataset
    episodes: int
    #: frames in the merged dataset
    frames: int
    #: data (parquet) files written
    data_files: int
    #: video (MP4) files written per video key
    video_files: dict[str, int]
    #: s, wall-clock time the pack took
    seconds: float


@dataclass(frozen=True)
class _Episode:
    """One shard episode on its way into the merged dataset."""

    shard: Shard
    entry: ManifestEntry
    record: dict[str, Any]
    episode_index: int  # in the merged dataset
    start: int  # its first frame's global index in the merged dataset


def _episodes(shards: list[Shard]) -> list[_Episode]:
    out: list[_Episode] = []
    start = 0
    seen: dict[str, Path] = {}
    for shard in shards:
        for entry, record in zip(shard.manifest.entries, shard.records, strict=True):
            if entry.source in seen:
                raise ShardError(f"shard {shard.root}: episode {entry.source} is also in shard "
                                 f"{seen[entry.source]}; a pack holds each source once")  # fmt: skip
            seen[entry.source] = shard.root
            out.append(_Episode(shard, entry, record, len(out), start))
            start += entry.n_frames
    return out


def _merged_tasks(shards: list[Shard]) -> list[str]:
    tasks: list[str] = []
    for shard in shards:
        tasks += [t for t in shard.tasks if t not in tasks]
    return tasks


def _renumbered(ep: _Episode, tasks: list[str]) -> tuple[pa.Table, float, dict[str, Any]]:
    """The episode's rows renumbered, its shard file's size (MiB, LeRobot's measure) and its record's new
    statistics of the renumbered columns."""
    path = ep.shard.root / ep.shard.layout.data_path(ep.entry.episode_index)
    task_map = np.array([tasks.index(t) for t in ep.shard.tasks], dtype=np.int64)
    try:
        table = renumbered_episode(path, source_episode=ep.entry.episode_index, length=ep.entry.n_frames,
                                   episode_index=ep.episode_index, start=ep.start, task_map=task_map)  # fmt: skip
        source_mb = parquet_size_mb(pq.read_metadata(path))
    except (OSError, ValueError) as exc:
        raise ShardError(f"shard {ep.shard.root}: episode {ep.entry.episode_index}: {exc}") from None
    stats = dict(ep.record["stats"])
    for col in ("episode_index", "index", "task_index"):
        if col in stats:
            stats[col] = st.to_json({col: st.feature_stats(table.column(col).to_numpy())})[col]
    record = {**ep.record, "episode_index": ep.episode_index, "stats": stats}
    return table, source_mb, record


def _pack_videos(build: Path, eps: list[_Episode], key: str, *, limit_mb: float, chunks_size: int,
                 fps: float) -> tuple[list[VideoSpan], int]:  # fmt: skip
    """Join each video file's episodes' MP4s; returns each episode's span and the number of files."""
    packer = FilePacker(limit_mb, chunks_size)
    groups: dict[tuple[int, int], list[_Episode]] = {}
    for ep in eps:
        src = ep.shard.root / ep.shard.layout.video_path(ep.entry.episode_index, key)
        if not src.exists():
            raise ShardError(f"shard {ep.shard.root}: {src.relative_to(ep.shard.root)} is missing")
        groups.setdefault(packer.place(src.stat().st_size / MIB), []).append(ep)
    spans: list[VideoSpan] = []
    for (c, f), members in groups.items():
        rel = PATHS["v3.0"]["video"].format(video_key=key, chunk_index=c, file_index=f)
        counts = [e.entry.n_frames for e in members]
        sources = [e.shard.root / e.shard.layout.video_path(e.entry.episode_index, key) for e in members]
        starts = concat_mp4(sources=sources, out=build / rel, frame_counts=counts, fps=fps)
        spans += [VideoSpan(c, f, s, s + n / fps) for s, n in zip(starts, counts, strict=True)]
    return spans, len(groups)


def _copy_v21(build: Path, ep: _Episode, table: pa.Table, layout: DatasetLayout, keys: list[str]) -> list[str]:
    """v2.1: the episode's rows and its own MP4s under its new index; returns their relative paths."""
    rel = layout.data_path(ep.episode_index)
    (build / rel).parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, build / rel)
    own = [rel]
    for key in keys:
        new = layout.video_path(ep.episode_index, key)
        (build / new).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(ep.shard.root / ep.shard.layout.video_path(ep.entry.episode_index, key), build / new)
        own.append(new)
    return own


def _placements(
    build: Path,
    eps: list[_Episode],
    keys: list[str],
    data_where: list[tuple[int, int]],
    *,
    video_mb: float,
    chunks_size: int,
    fps: float,
) -> tuple[list[EpisodePlacement], dict[str, int]]:
    """v3.0: the packed videos written; returns where each episode is and the video files per key."""
    spans: dict[str, list[VideoSpan]] = {}
    n_videos: dict[str, int] = {}
    for key in keys:
        spans[key], n_videos[key] = _pack_videos(build, eps, key, limit_mb=video_mb, chunks_size=chunks_size,
                                                 fps=fps)  # fmt: skip
    return [EpisodePlacement(data_where[i], {k: spans[k][i] for k in keys}) for i in range(len(eps))], n_videos


def _build(build: Path, shards: list[Shard], *, data_mb: float, video_mb: float) -> tuple[int, dict[str, int]]:
    """Write the merged dataset into ``build``; returns (data files, video files per key)."""
    first = shards[0]
    version, layout = first.version, first.layout
    fps = float(first.export_settings.get("fps", first.info["fps"]))
    eps, tasks, keys = _episodes(shards), _merged_tasks(shards), first.video_keys
    records: list[dict[str, Any]] = []
    files: list[list[str]] = []
    data = PackedDataWriter(build, limit_mb=data_mb, chunks_size=layout.chunks_size)
    data_where: list[tuple[int, int]] = []
    try:
        for ep in eps:
            table, source_mb, record = _renumbered(ep, tasks)
            records.append(record)
            if version == "v3.0":
                data_where.append(data.add(table, source_mb=source_mb))
                files.append([data.files[-1]])
            else:
                files.append(_copy_v21(build, ep, table, layout, keys))
    finally:
        data.close()
    placements: list[EpisodePlacement] | None = None
    n_data, n_videos = len(eps), {k: len(eps) for k in keys}
    if version == "v3.0":
        n_data = len(data.files)
        placements, n_videos = _placements(build, eps, keys, data_where, video_mb=video_mb,
                                           chunks_size=layout.chunks_size, fps=fps)  # fmt: skip
        video = PATHS["v3.0"]["video"]
        for own, p in zip(files, placements, strict=True):
            own += [video.format(video_key=k, chunk_index=s.chunk_index, file_index=s.file_index)
                    for k, s in p.videos.items()]  # fmt: skip

    settings = dict(first.manifest.settings)
    if version == "v3.0":
        settings[PACKED_SETTING] = {"data_files_size_in_mb": data_mb, "video_files_size_in_mb": video_mb}
    manifest = Manifest(build, version, settings)
    for ep, own, record in zip(eps, files, records, strict=True):
        atomic_write_text(build / layout.record_path(ep.episode_index), dataset_json(record))
        # v2.1 files are the episode's own: hashed as the writer hashes them; a packed file is shared
        digest = content_hash(build, own) if version == "v2.1" else ep.entry.content_hash
        manifest.entries.append(replace(ep.entry, episode_index=ep.episode_index, files=tuple(sorted(own)),
                                        content_hash=digest))  # fmt: skip
    manifest.save()
    write_meta(build, manifest, records, tasks, layout=layout, robot_type=str(first.info.get("robot_type")), fps=fps,
               placements=placements, data_files_size_in_mb=data_mb, video_files_size_in_mb=video_mb)  # fmt: skip
    atomic_write_text(build / PACK_RECORD, dataset_json(_pack_record(shards, eps, data_mb, video_mb)))
    return n_data, n_videos


def _pack_record(shards: list[Shard], eps: list[_Episode], data_mb: float, video_mb: float) -> dict[str, Any]:
    return {
        "shards": [
            {
                "root": str(s.root),
                "episodes": [
                    {"episode_index": e.episode_index, "shard_episode_index": e.entry.episode_index,
                     "source": e.entry.source, "export_hash": e.entry.export_hash,
                     "content_hash": e.entry.content_hash}  # fmt: skip
                    for e in eps
                    if e.shard is s
                ],
            }
            for s in shards
        ],
        "data_files_size_in_mb": data_mb,
        "video_files_size_in_mb": video_mb,
    }


def _check_out(out: Path, shards: list[Shard]) -> None:
    """``out`` is missing, an empty folder or a dataset this exporter wrote, and none of the shards."""
    if any(out.resolve() == s.root.resolve() or out.resolve() in s.root.resolve().parents for s in shards):
        raise PackOutputError(f"{out}: is (or holds) one of the shards; pack into another folder")
    if out.exists() and not out.is_dir():
        raise PackOutputError(f"{out}: not a folder (expected the merged dataset's folder)")
    if out.is_dir() and any(out.iterdir()) and not (out / MANIFEST_NAME).is_file():
        raise PackOutputError(f"{out}: holds files not written by this exporter (no {MANIFEST_NAME}); packing "
                              "would replace them: choose another folder")  # fmt: skip


def pack_datasets(
    *,
    shards: Sequence[Path],
    out: Path,
    data_files_size_in_mb: float = DATA_FILES_SIZE_IN_MB,
    video_files_size_in_mb: float = VIDEO_FILES_SIZE_IN_MB,
) -> PackReport:
    """Merge ``shards`` (datasets written by LeRobotWriter, in the wanted episode order, all of one codebase
    version, fps, features and export settings) into the dataset ``out``, replacing it as a whole (see the module
    docstring). ShardError naming the shard when one cannot be merged, PackOutputError when ``out`` is not a
    folder it may replace; ``out`` is then left as it was."""
    t0 = time.perf_counter()
    loaded = load_shards([Path(s) for s in shards])
    out = Path(out)
    _check_out(out, loaded)
    with replaced_folder(out) as build:
        n_data, n_videos = _build(build, loaded, data_mb=float(data_files_size_in_mb),
                                  video_mb=float(video_files_size_in_mb))  # fmt: skip
    return PackReport(
        episodes=sum(len(s.manifest.entries) for s in loaded),
        frames=sum(e.n_frames for s in loaded for e in s.manifest.entries),
        data_files=n_data,
        video_files=n_videos,
        seconds=time.perf_counter() - t0,
    )
