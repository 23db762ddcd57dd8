"""The LeRobot dataset writer: episodes appended one at a time, resumably (the on-disk layouts:
:mod:`robopaint_studio.export.lerobot`).

Per-episode files make every episode an independent unit: it is staged under ``.export/staging``, moved into
place when complete, then committed to ``manifest.json`` (atomic); the ``meta/`` files are rebuilt (atomically,
each) from the manifest after every episode (:mod:`.meta`). Opening a writer removes the staging folder and any
episode file whose index is not in the manifest, so a killed export never leaves a partial episode visible and a
re-run resumes where it stopped (skipping episodes whose source and export hash match), ending byte-identical to
an uninterrupted run.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from robopaint_studio.atomic import atomic_write_text, remove_stale_temporaries_under
from robopaint_studio.review.records import EpisodeReview

from .. import stats as st
from ..features import state_action
from ..manifest import Manifest, ManifestEntry, content_hash
from .data import refuse_non_finite, write_frames
from .episode_data import EpisodeData
from .layout import DEFAULT_CHUNK_SIZE, DatasetLayout, Version, check_codebase_version
from .meta import dataset_json, write_meta
from .schema import dataset_features
from .shards import PACKED_SETTING
from .video import encode_view, views_executor

__all__ = ["ExportResult", "LeRobotWriter"]


@dataclass(frozen=True)
class ExportResult:
    """What :meth:`LeRobotWriter.add_episode` did: the episode index, whether it was skipped, frames, seconds."""

    episode_index: int
    skipped: bool
    n_frames: int
    seconds: float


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
        self.version: Version = check_codebase_version(codebase_version)
        self.root = Path(root)
        self.fps = float(fps)
        self.robot_type = robot_type
        self.codec, self.crf, self.gop, self.preset = codec, int(crf), int(gop), preset
        self.chunks_size = int(chunks_size)
        self.encoder_threads = encoder_threads
        self.content = json.loads(json.dumps(content or {}))  # as the manifest will read it back
        self.root.mkdir(parents=True, exist_ok=True)
        self.manifest = Manifest.load(self.root, codebase_version)
        if PACKED_SETTING in self.manifest.settings:
            # its files hold several episodes each: appending one file per episode would overwrite them
            raise ValueError(f"{self.root} is a packed dataset (pack_datasets); export into a shard and pack again")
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

    @property
    def layout(self) -> DatasetLayout:
        """Where this dataset's files go (:mod:`.layout`)."""
        return DatasetLayout(self.version, self.chunks_size)

    def data_path(self, episode_index: int) -> str:
        """Relative path of an episode's parquet file."""
        return self.layout.data_path(episode_index)

    def video_path(self, episode_index: int, video_key: str) -> str:
        """Relative path of an episode's MP4 for ``video_key`` (``observation.images.<view>``)."""
        return self.layout.video_path(episode_index, video_key)

    def _recover(self) -> None:
        """Drop staged work, episode files not committed to the manifest and the temporary files of killed writers
        (meta files, the manifest); rebuild ``meta/`` from the manifest."""
        shutil.rmtree(self.root / ".export" / "staging", ignore_errors=True)
        remove_stale_temporaries_under(self.root)
        n = len(self.manifest.entries)
        layout = self.layout
        for top in ("data", "videos", ".export/episodes"):
            base = self.root / top
            if not base.exists():
                continue
            for p in sorted(base.rglob("*")):
                if not p.is_file():
                    continue
                rel = p.relative_to(self.root).as_posix()
                idx = layout.record_index(rel) if rel.startswith(".export/") else layout.episode_of(rel)
                if (idx is not None and idx >= n) or p.name.startswith("."):
                    p.unlink()
        if n:
            self._write_meta()

    # ------------------------------------------------------------------ episodes

    def needs_export(self, source: str, params_hash: str) -> bool:
        """False when ``source`` is in the manifest with the same export hash (a re-run skips it)."""
        e = self.manifest.find(str(source))
        return e is None or e.export_hash != self.export_hash(params_hash)

    def add_episode(
        self,
        data: EpisodeData,
        *,
        source: str | Path,
        params_hash: str,
        review: EpisodeReview | None = None,
        executor: Executor | None = None,
        occlusion: dict[str, dict[str, Any]] | None = None,
        dropped_frames: list[int] | None = None,
        physics: dict[str, Any] | None = None,
    ) -> ExportResult:
        """Export ``data`` (from ``source``, retargeted under ``params_hash``) unless already exported.

        ``review``: the episode's :class:`~robopaint_studio.review.records.EpisodeReview`, recorded in the
        manifest (its status, and who decided it when). A source already exported under another hash is
        re-exported in place (same episode index; its frame count must not change). ``executor``: worker
        processes (:func:`~robopaint_studio.export.workers.view_pool`) to paint spawnable views in, kept open
        across episodes by the caller (default: a pool per episode when there are several views). ``occlusion``:
        the per-view occlusion record kept in the episode's manifest entry (see :mod:`.manifest`).
        ``dropped_frames``: the source frames left out of ``data`` (non-finite values), kept in the manifest, as
        is ``physics``, the episode's physics-check summary.
        Non-finite state, action or tactile values are refused (ValueError naming the frames).
        """
        try:
            return self._add_episode(data, source=str(source), params_hash=params_hash, review=review,
                                     executor=executor, occlusion=occlusion,
                                     dropped_frames=dropped_frames, physics=physics)  # fmt: skip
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
        review: EpisodeReview | None,
        executor: Executor | None,
        occlusion: dict[str, dict[str, Any]] | None = None,
        dropped_frames: list[int] | None = None,
        physics: dict[str, Any] | None = None,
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
        refuse_non_finite(source, {"observation.state": state, "action": action, "observation.tactile": tactile})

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
        with views_executor(data.images, executor) as pool:
            for view, frames in data.images.items():
                key = f"observation.images.{view}"
                rel = self.video_path(ep, key)
                jobs[view] = (key, rel, pool.submit(encode_view, frames, staging / rel, n, sample, self._encoding()))
            for view, (key, rel, job) in jobs.items():
                acc, size = job.result()
                image_sizes[view] = size
                ep_stats[key] = acc.result()
                staged.append(rel)

        features = dataset_features(data, image_sizes, codec=self.codec, fps=self.fps)
        known = self.manifest.settings.get("features")
        others = [e for e in self.manifest.entries if e.episode_index != ep]
        if known is not None and others and known != features:
            raise ValueError("episode features differ from the dataset's (names, shapes or image sizes)")

        rel = self.data_path(ep)
        numeric = write_frames(staging / rel, state, action, tactile, episode_index=ep, start=start,
                               task_index=task_index, fps=self.fps)  # fmt: skip
        staged.append(rel)
        for k, v in numeric.items():
            ep_stats[k] = st.feature_stats(v)
        ordered = {k: ep_stats[k] for k in features if k in ep_stats}
        record = {"episode_index": ep, "tasks": [data.task], "length": n, "stats": st.to_json(ordered)}
        atomic_write_text(staging / self.layout.record_path(ep), dataset_json(record))

        # move into place (videos, the episode's record, then data), then commit to the manifest
        files = [r for r in staged if r.endswith(".mp4")] + [r for r in staged if not r.endswith(".mp4")]
        for r in [*files[:-1], self.layout.record_path(ep), files[-1]]:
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
                review_status=None if review is None else review.status,
                # the decision's own who and when (a later note or tag edit is not the approval)
                review_user=None if review is None else review.status_by or review.updated_by,
                review_time=None if review is None else review.status_at or review.updated_at,
                occlusion=occlusion,
                dropped_frames=dropped_frames or None,
                physics=physics,
            )
        )
        self._write_meta()
        return ExportResult(ep, False, n, time.perf_counter() - t0)

    def _encoding(self) -> dict[str, Any]:
        """Keyword arguments of :class:`~robopaint_studio.video.encode.VideoEncoder` for this dataset's videos."""
        return {"codec": self.codec, "fps": self.fps, "gop": self.gop, "crf": self.crf, "preset": self.preset,
                "threads": self.encoder_threads}  # fmt: skip

    def _tasks(self, exclude: int | None = None) -> list[str]:
        out: list[str] = []
        for e in self.manifest.entries:
            if e.episode_index != exclude and e.task not in out:
                out.append(e.task)
        return out

    def _records(self) -> list[dict[str, Any]]:
        return [
            json.loads((self.root / self.layout.record_path(e.episode_index)).read_text(encoding="utf-8"))
            for e in self.manifest.entries
        ]

    def _write_meta(self) -> None:
        """Rebuild ``meta/`` from the manifest and the per-episode records (each file atomically: :mod:`.meta`)."""
        write_meta(self.root, self.manifest, self._records(), self._tasks(), layout=self.layout,
                   robot_type=self.robot_type, fps=self.fps)  # fmt: skip
