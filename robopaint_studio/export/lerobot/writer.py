"""Write LeRobot datasets (v3.0 by default, v2.1 for openpi) with pyarrow + PyAV, one episode at a time, resumably.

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

import hashlib
import json
import os
import re
import shutil
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import Executor, ThreadPoolExecutor
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from robopaint_studio.atomic import atomic_path, atomic_write_text, remove_stale_temporaries_under
from robopaint_studio.video.encode import VideoEncoder

from . import stats as st
from .features import ROTATION_INFO, HandArrays, state_action, state_names
from .manifest import Manifest, ManifestEntry, content_hash
from .workers import view_pool

__all__ = ["CODEBASE_VERSIONS", "EpisodeData", "ExportResult", "LeRobotWriter", "encode_view"]

CODEBASE_VERSIONS = ("v3.0", "v2.1")
Version = Literal["v3.0", "v2.1"]
DEFAULT_CHUNK_SIZE = 1000
DATA_FILES_SIZE_IN_MB = 100
VIDEO_FILES_SIZE_IN_MB = 200
PATHS: dict[str, dict[str, str]] = {
    "v3.0": {
        "data": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4",
    },
    "v2.1": {
        "data": "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet",
        "video": "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4",
    },
}
DEFAULT_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
_STATE_INFO = (
    "per hand, right first then left: wrist position (3, m) and wrist rotation (3, axis-angle rotation vector, rad)"
    " of T_robotbase_wrist = T_robotbase_world @ T_world_wrist, then DexH13 joints (16, rad); then arm joints (rad)"
)
_ACTION_INFO = "a = [pos(3), rot(3), j_dex(16)] per hand (right first) = the next frame's hand state; last repeats"


@dataclass
class EpisodeData:
    """One retargeted, robot-replayed episode as plain arrays (n frames at ``fps``).

    ``hands``: {"right"/"left": :class:`HandArrays`} (T_world_wrist (n, 4, 4) m, q (n, 16) rad).
    ``T_world_robotbase`` (4, 4): robot base -> DF-2 world (None: poses stay in the world frame).
    ``arm_q`` (n, n_arm) rad with ``arm_joint_names``. ``images``: {view: iterable of n (H, W, 3) uint8 RGB
    frames}, consumed once, streamed into the encoder. ``tactile`` (n, n_pads) per-pad totals with
    ``tactile_names``.
    """

    task: str
    fps: float
    hands: dict[str, HandArrays]
    images: dict[str, Iterable[np.ndarray]] = field(default_factory=dict)
    T_world_robotbase: np.ndarray | None = None
    arm_q: np.ndarray | None = None
    arm_joint_names: tuple[str, ...] = ()
    tactile: np.ndarray | None = None
    tactile_names: tuple[str, ...] = ()
    tactile_unit: str = "per-pad total of the synthesised DexH13 taxel signals"

    @property
    def n_frames(self) -> int:
        return next(iter(self.hands.values())).n_frames


@dataclass(frozen=True)
class ExportResult:
    """What :meth:`LeRobotWriter.add_episode` did: the episode index, whether it was skipped, frames, seconds."""

    episode_index: int
    skipped: bool
    n_frames: int
    seconds: float


def _jdump(obj: Any) -> str:
    # strict JSON: a NaN that got this far is an error, not a file other readers reject
    return json.dumps(obj, indent=4, ensure_ascii=False, allow_nan=False) + "\n"


def _fixed_list(a: np.ndarray) -> pa.FixedSizeListArray:
    """(n, d) float32 rows as ``fixed_size_list<float>[d]`` (what ``datasets`` writes for ``Sequence(length=d)``)."""
    a = np.ascontiguousarray(a, dtype=np.float32)
    return pa.FixedSizeListArray.from_arrays(pa.array(a.reshape(-1), type=pa.float32()), a.shape[1])


def _fps_value(fps: float) -> int | float:
    return int(fps) if float(fps).is_integer() else float(fps)


class LeRobotWriter:
    """Append episodes to a LeRobot dataset at ``root`` (created if needed; resumed if it has a manifest).

    ``codec`` / ``crf`` / ``gop`` / ``preset``: video encoding (part of the export hash). ``robot_type`` is written to
    ``info.json``. ``content``: whatever else decides an episode's content (e.g. the views, image size and fit,
    the arm), JSON-able; like the encoding, it is part of the export hash and a dataset reopened with another
    one is refused. The features (state / action names, image sizes, tactile) are fixed by the first episode and
    every later one must match.
    """

    def __init__(
        self,
        root: str | Path,
        *,
        fps: float,
        codebase_version: Version = "v3.0",
        robot_type: str = "dexh13",
        codec: Literal["h264", "hevc"] = "h264",
        crf: int = 23,
        gop: int = 10,
        preset: str = "ultrafast",
        chunks_size: int = DEFAULT_CHUNK_SIZE,
        encoder_threads: int | None = None,
        content: dict[str, Any] | None = None,
    ) -> None:
        if codebase_version not in CODEBASE_VERSIONS:
            raise ValueError(f"codebase_version must be one of {CODEBASE_VERSIONS}, not {codebase_version!r}")
        self.root = Path(root)
        self.version: Version = codebase_version
        self.fps = float(fps)
        self.robot_type = robot_type
        self.codec, self.crf, self.gop, self.preset = codec, int(crf), int(gop), preset
        self.chunks_size = int(chunks_size)
        self.encoder_threads = encoder_threads
        self.content = json.loads(json.dumps(content or {}))  # as the manifest will read it back
        self.root.mkdir(parents=True, exist_ok=True)
        self.manifest = Manifest.load(self.root, codebase_version)
        settings = self._export_settings()
        if self.manifest.entries and self.manifest.settings.get("export") != settings:
            raise ValueError(f"{self.root} was exported with {self.manifest.settings.get('export')}, not {settings}")
        self.manifest.settings["export"] = settings
        self._recover()

    # ------------------------------------------------------------------ paths

    def _export_settings(self) -> dict[str, Any]:
        return {
            "codebase_version": self.version,
            "fps": self.fps,
            "robot_type": self.robot_type,
            "codec": self.codec,
            "crf": self.crf,
            "gop": self.gop,
            "preset": self.preset,
            "chunks_size": self.chunks_size,
            **({"content": self.content} if self.content else {}),
        }

    def export_hash(self, params_hash: str) -> str:
        """SHA-256 (16 hex) of the retargeting ``params_hash`` and the export settings: the skip key."""
        blob = json.dumps({"params": params_hash, "export": self._export_settings()}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def data_path(self, episode_index: int) -> str:
        """Relative path of an episode's parquet file."""
        c, f = divmod(episode_index, self.chunks_size)
        return PATHS[self.version]["data"].format(
            chunk_index=c, file_index=f, episode_chunk=c, episode_index=episode_index
        )

    def video_path(self, episode_index: int, video_key: str) -> str:
        """Relative path of an episode's MP4 for ``video_key`` (``observation.images.<view>``)."""
        c, f = divmod(episode_index, self.chunks_size)
        return PATHS[self.version]["video"].format(
            chunk_index=c, file_index=f, episode_chunk=c, episode_index=episode_index, video_key=video_key
        )

    def _sidecar(self, episode_index: int) -> str:
        return f".export/episodes/episode_{episode_index:06d}.json"

    def _episode_of(self, rel: str) -> int | None:
        if self.version == "v3.0":
            m = re.search(r"chunk-(\d+)/file-(\d+)\.(parquet|mp4)$", rel)
            return None if m is None else int(m.group(1)) * self.chunks_size + int(m.group(2))
        m = re.search(r"episode_(\d+)\.(parquet|mp4)$", rel)
        return None if m is None else int(m.group(1))

    def _recover(self) -> None:
        """Drop staged work, episode files not committed to the manifest and the temporary files of killed writers
        (meta files, the manifest); rebuild ``meta/`` from the manifest."""
        shutil.rmtree(self.root / ".export" / "staging", ignore_errors=True)
        remove_stale_temporaries_under(self.root)
        n = len(self.manifest.entries)
        for top in ("data", "videos", ".export/episodes"):
            base = self.root / top
            if not base.exists():
                continue
            for p in sorted(base.rglob("*")):
                if not p.is_file():
                    continue
                rel = p.relative_to(self.root).as_posix()
                if rel.startswith(".export/"):
                    m = re.search(r"episode_(\d+)\.json$", rel)
                    idx = None if m is None else int(m.group(1))
                else:
                    idx = self._episode_of(rel)
                if (idx is not None and idx >= n) or p.name.startswith("."):
                    p.unlink()
        if n:
            self._write_meta()

    # ------------------------------------------------------------------ episodes

    def needs_export(self, source: str, params_hash: str) -> bool:
        """False when ``source`` is in the manifest with the same export hash (a re-run skips it)."""
        e = self.manifest.find(str(source))
        return e is None or e.export_hash != self.export_hash(params_hash)

    def _features(self, data: EpisodeData, image_sizes: dict[str, tuple[int, int]]) -> dict[str, Any]:
        sides = [s for s in ("right", "left") if s in data.hands]
        s_names, a_names = state_names(sides, tuple(data.arm_joint_names) if data.arm_q is not None else ())
        feats: dict[str, Any] = {
            "observation.state": {
                "dtype": "float32",
                "shape": [len(s_names)],
                "names": s_names,
                "info": {"layout": _STATE_INFO, "rotation": ROTATION_INFO, "units": "m, rad"},
            },
            "action": {
                "dtype": "float32",
                "shape": [len(a_names)],
                "names": a_names,
                "info": {"layout": _ACTION_INFO, "rotation": ROTATION_INFO, "units": "m, rad"},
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
                    "video.codec": self.codec,
                    "video.pix_fmt": "yuv420p",
                    "video.is_depth_map": False,
                    "video.fps": _fps_value(self.fps),
                    "video.channels": 3,
                    "has_audio": False,
                },
            }
        feats.update(DEFAULT_FEATURES)
        return feats

    def add_episode(
        self,
        data: EpisodeData,
        *,
        source: str | Path,
        params_hash: str,
        review: Any = None,
        executor: Executor | None = None,
        occlusion: dict[str, dict[str, Any]] | None = None,
        dropped_frames: list[int] | None = None,
    ) -> ExportResult:
        """Export ``data`` (from ``source``, retargeted under ``params_hash``) unless already exported.

        ``review``: an :class:`~robopaint_studio.review.store.EpisodeReview` (or anything with ``status``,
        ``updated_by``, ``updated_at``) recorded in the manifest. A source already exported under another hash is
        re-exported in place (same episode index; its frame count must not change). ``executor``: worker
        processes (:func:`~robopaint_studio.export.workers.view_pool`) to paint spawnable views in, kept open
        across episodes by the caller (default: a pool per episode when there are several views). ``occlusion``:
        the per-view occlusion record kept in the episode's manifest entry (see :mod:`.manifest`).
        ``dropped_frames``: the source frames left out of ``data`` (non-finite values), kept in the manifest.
        Non-finite state, action or tactile values are refused (ValueError naming the frames).
        """
        try:
            return self._add_episode(data, source=str(source), params_hash=params_hash, review=review,
                                     executor=executor, occlusion=occlusion,
                                     dropped_frames=dropped_frames)  # fmt: skip
        except BaseException:
            # a failed episode leaves nothing behind (a killed one: cleaned up when the next writer opens)
            shutil.rmtree(self.root / ".export" / "staging", ignore_errors=True)
            raise

    def _add_episode(
        self,
        data: EpisodeData,
        *,
        source: str,
        params_hash: str,
        review: Any,
        executor: Executor | None,
        occlusion: dict[str, dict[str, Any]] | None = None,
        dropped_frames: list[int] | None = None,
    ) -> ExportResult:
        t0 = time.perf_counter()
        if abs(float(data.fps) - self.fps) > 1e-9:
            raise ValueError(f"episode fps {data.fps} != dataset fps {self.fps}")
        ehash = self.export_hash(params_hash)
        prev = self.manifest.find(source)
        if prev is not None and prev.export_hash == ehash:
            return ExportResult(prev.episode_index, True, prev.n_frames, time.perf_counter() - t0)
        ep = prev.episode_index if prev is not None else len(self.manifest.entries)
        n = data.n_frames
        if prev is not None and prev.n_frames != n and ep != len(self.manifest.entries) - 1:
            raise ValueError(
                f"re-exporting episode {ep} with {n} frames instead of {prev.n_frames} would shift 'index'"
            )
        state, action = state_action(data.hands, data.T_world_robotbase, data.arm_q)
        tactile = None
        if data.tactile is not None:
            tactile = np.asarray(data.tactile, dtype=np.float32)
            if tactile.shape != (n, len(data.tactile_names)):
                raise ValueError(f"expected tactile ({n}, {len(data.tactile_names)}), got {tactile.shape}")
        _check_finite(source, {"observation.state": state, "action": action, "observation.tactile": tactile})

        tasks = self._tasks(exclude=ep)
        task_index = tasks.index(data.task) if data.task in tasks else len(tasks)
        start = sum(e.n_frames for e in self.manifest.entries[:ep])

        staging = self.root / ".export" / "staging"
        shutil.rmtree(staging, ignore_errors=True)
        staged: list[str] = []
        # videos first: they are the slow part and can fail mid-episode
        sample = st.image_sample_indices(n)
        image_sizes: dict[str, tuple[int, int]] = {}
        ep_stats: dict[str, dict[str, np.ndarray]] = {}
        jobs = {}
        with _view_pool(data.images, executor) as pool:
            for view, frames in data.images.items():
                key = f"observation.images.{view}"
                rel = self.video_path(ep, key)
                jobs[view] = (key, rel, pool.submit(encode_view, frames, staging / rel, n, sample, self._encoding()))
            for view, (key, rel, job) in jobs.items():
                acc, size = job.result()
                image_sizes[view] = size
                ep_stats[key] = acc.result()
                staged.append(rel)

        features = self._features(data, image_sizes)
        known = self.manifest.settings.get("features")
        others = [e for e in self.manifest.entries if e.episode_index != ep]
        if known is not None and others and known != features:
            raise ValueError("episode features differ from the dataset's (names, shapes or image sizes)")

        cols: dict[str, pa.Array] = {"observation.state": _fixed_list(state), "action": _fixed_list(action)}
        if tactile is not None:
            cols["observation.tactile"] = _fixed_list(tactile)
        frame_index = np.arange(n, dtype=np.int64)
        timestamp = (frame_index / self.fps).astype(np.float32)
        cols["timestamp"] = pa.array(timestamp, type=pa.float32())
        cols["frame_index"] = pa.array(frame_index, type=pa.int64())
        cols["episode_index"] = pa.array(np.full(n, ep, dtype=np.int64), type=pa.int64())
        cols["index"] = pa.array(start + frame_index, type=pa.int64())
        cols["task_index"] = pa.array(np.full(n, task_index, dtype=np.int64), type=pa.int64())
        rel = self.data_path(ep)
        with atomic_path(staging / rel) as tmp:
            pq.write_table(pa.table(cols), tmp)
        staged.append(rel)

        numeric = {"observation.state": state, "action": action}
        if tactile is not None:
            numeric["observation.tactile"] = tactile
        numeric.update(
            timestamp=timestamp,
            frame_index=frame_index,
            episode_index=np.full(n, ep),
            index=start + frame_index,
            task_index=np.full(n, task_index),
        )
        for k, v in numeric.items():
            ep_stats[k] = st.feature_stats(v)
        ordered = {k: ep_stats[k] for k in features if k in ep_stats}
        record = {"episode_index": ep, "tasks": [data.task], "length": n, "stats": st.to_json(ordered)}
        atomic_write_text(staging / self._sidecar(ep), _jdump(record))

        # move into place (videos, sidecar, then data), then commit to the manifest
        files = [r for r in staged if r.endswith(".mp4")] + [r for r in staged if not r.endswith(".mp4")]
        for r in [*files[:-1], self._sidecar(ep), files[-1]]:
            (self.root / r).parent.mkdir(parents=True, exist_ok=True)
            os.replace(staging / r, self.root / r)
        shutil.rmtree(staging, ignore_errors=True)
        self.manifest.settings["features"] = features
        self.manifest.put(
            ManifestEntry(
                episode_index=ep,
                source=source,
                task=data.task,
                n_frames=n,
                params_hash=params_hash,
                export_hash=ehash,
                content_hash=content_hash(self.root, staged),
                files=tuple(sorted(staged)),
                review_status=getattr(review, "status", None),
                # the decision's own who and when (a later note or tag edit is not the approval)
                review_user=getattr(review, "status_by", None) or getattr(review, "updated_by", None),
                review_time=getattr(review, "status_at", None) or getattr(review, "updated_at", None),
                occlusion=occlusion,
                dropped_frames=dropped_frames or None,
            )
        )
        self._write_meta()
        return ExportResult(ep, False, n, time.perf_counter() - t0)

    def _encoding(self) -> dict[str, Any]:
        """Keyword arguments of :class:`~robopaint_studio.video.encode.VideoEncoder` for this dataset's videos."""
        return {"codec": self.codec, "fps": self.fps, "gop": self.gop, "crf": self.crf, "preset": self.preset,
                "threads": self.encoder_threads}  # fmt: skip

    # ------------------------------------------------------------------ meta

    def _tasks(self, exclude: int | None = None) -> list[str]:
        out: list[str] = []
        for e in self.manifest.entries:
            if e.episode_index != exclude and e.task not in out:
                out.append(e.task)
        return out

    def _records(self) -> list[dict[str, Any]]:
        return [
            json.loads((self.root / self._sidecar(e.episode_index)).read_text(encoding="utf-8"))
            for e in self.manifest.entries
        ]

    def _write_meta(self) -> None:
        """Rebuild ``meta/`` from the manifest and the per-episode records (each file atomically)."""
        entries = self.manifest.entries
        features: dict[str, Any] = self.manifest.settings["features"]
        records = self._records()
        tasks = self._tasks()
        video_keys = [k for k, f in features.items() if f["dtype"] == "video"]
        n_ep, n_frames = len(entries), sum(e.n_frames for e in entries)
        info: dict[str, Any] = {
            "codebase_version": self.version,
            "robot_type": self.robot_type,
            "total_episodes": n_ep,
            "total_frames": n_frames,
            "total_tasks": len(tasks),
        }
        if self.version == "v2.1":
            info["total_videos"] = n_ep * len(video_keys)
            info["total_chunks"] = (n_ep - 1) // self.chunks_size + 1 if n_ep else 0
        info["chunks_size"] = self.chunks_size
        if self.version == "v3.0":
            info["data_files_size_in_mb"] = DATA_FILES_SIZE_IN_MB
            info["video_files_size_in_mb"] = VIDEO_FILES_SIZE_IN_MB
        info.update(
            fps=_fps_value(self.fps),
            splits={"train": f"0:{n_ep}"},
            data_path=PATHS[self.version]["data"],
            video_path=PATHS[self.version]["video"] if video_keys else None,
            features=features,
        )
        meta = self.root / "meta"
        per_ep = [st.from_json(r["stats"]) for r in records]
        try:
            stats = _jdump(st.to_json(st.aggregate_stats(per_ep)))
        except ValueError as exc:  # an episode recorded by an older version with non-finite values
            raise ValueError(f"{self.root}: {exc}: an episode's record holds non-finite statistics; export into a "
                             "new folder") from None  # fmt: skip
        atomic_write_text(meta / "stats.json", stats)
        if self.version == "v2.1":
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
            self._write_tasks_parquet(meta / "tasks.parquet", tasks)
            self._write_episodes_parquet(meta / "episodes/chunk-000/file-000.parquet", records, video_keys)
        atomic_write_text(meta / "info.json", _jdump(info))

    @staticmethod
    def _write_tasks_parquet(path: Path, tasks: list[str]) -> None:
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

    def _write_episodes_parquet(self, path: Path, records: list[dict[str, Any]], video_keys: list[str]) -> None:
        rows: list[dict[str, Any]] = []
        start = 0
        for r in records:
            ep, n = int(r["episode_index"]), int(r["length"])
            c, f = divmod(ep, self.chunks_size)
            row: dict[str, Any] = {
                "episode_index": ep,
                "tasks": r["tasks"],
                "length": n,
                "data/chunk_index": c,
                "data/file_index": f,
                "dataset_from_index": start,
                "dataset_to_index": start + n,
            }
            for k in video_keys:
                row[f"videos/{k}/chunk_index"] = c
                row[f"videos/{k}/file_index"] = f
                row[f"videos/{k}/from_timestamp"] = 0.0
                row[f"videos/{k}/to_timestamp"] = n / self.fps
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


def _check_finite(source: str, arrays: dict[str, np.ndarray | None]) -> None:
    """ValueError naming ``source``, the feature and its frames when any of ``arrays`` is not finite."""
    for name, values in arrays.items():
        if values is None:
            continue
        rows = np.flatnonzero(~np.isfinite(np.asarray(values, dtype=np.float64)).all(axis=1))
        if rows.size:
            more = ", ..." if rows.size > 10 else ""
            raise ValueError(f"{source}: {name} is not finite in {rows.size} frame(s) (frames {rows[:10].tolist()}"
                             f"{more}): refused, the dataset statistics would be NaN")  # fmt: skip


def encode_view(
    frames: Iterable[np.ndarray], out: Path, n: int, sample: np.ndarray, encoding: dict[str, Any]
) -> tuple[st.ImageStatsAccumulator, tuple[int, int]]:
    """Encode exactly ``n`` frames to ``out`` (MP4, atomically) with ``encoding`` (VideoEncoder keywords);
    returns (stats of the ``sample`` frames, (H, W)). Module-level so that a worker process can run it."""
    it: Iterator[np.ndarray] = iter(frames)
    want = set(np.asarray(sample).tolist())
    acc = st.ImageStatsAccumulator()
    try:
        first = np.asarray(next(it))
    except StopIteration:
        raise ValueError(f"{out.name}: no frames") from None
    h, w = first.shape[:2]
    count = 0
    with atomic_path(out) as tmp:
        enc = VideoEncoder(tmp, container="mp4", width=w, height=h, **encoding)
        try:
            frame: np.ndarray | None = first
            while frame is not None:
                if count >= n:
                    raise ValueError(f"{out.name}: more than {n} frames")
                enc.add(frame)
                if count in want:
                    acc.add(frame)
                count += 1
                frame = next(it, None)
        finally:
            enc.close()
        if count != n:
            raise ValueError(f"{out.name}: {count} frames, expected {n}")
    return acc, (int(h), int(w))


def _view_pool(images: dict[str, Iterable[np.ndarray]], executor: Executor | None) -> AbstractContextManager:
    """Where the views are painted and encoded, one worker each (at most one per core): worker processes when
    every frame source is ``spawnable`` (picklable, e.g. :class:`~robopaint_studio.export.episode.PaintedFrames`;
    ``executor`` when given, else a pool of its own), else threads (OpenCV and x264 release the interpreter)."""
    workers = max(1, min(len(images), os.cpu_count() or 1))
    if all(getattr(f, "spawnable", False) for f in images.values()):
        if executor is not None:
            return nullcontext(executor)
        if workers > 1:
            return view_pool(workers)
    return ThreadPoolExecutor(workers)
