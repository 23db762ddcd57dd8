"""The :class:`Studio`: the workstation's state and actions for one served folder, put together from its parts
(:mod:`.cameras`, :mod:`.frames`, :mod:`.retargeting`, :mod:`.physics`, :mod:`.robot`, :mod:`.review`), with
what concerns the folder itself: its listing, opening an episode, its Rerun recording, shutting down."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ...episode import open_episode
from ...episode.catalog import EpisodeEntry, resolve_inside, scan_folder
from ...episode.inspect import episode_anomalies
from ...overlay.overlay_models import OverlayModels
from ...render.views import has_video
from ...retarget import (
    RetargetParams,
    RetargetSession,
    load_preset,
    preset_for_object,
)
from ...review.sidecar import EpisodeSidecar
from ...review.store import STATUSES, EpisodeReview
from .cameras import StudioCameras
from .physics import StudioPhysics
from .records import LoadedEpisode
from .review import StudioReview

__all__ = ["Studio"]


class Studio(StudioPhysics, StudioCameras, StudioReview):
    """State and actions of the workstation serving ``folder`` (only files under it can be opened).

    ``user``: recorded with every review change. ``hand_urdf`` / ``glove_urdf``: DexH13 / glove URDFs to
    use instead of ours (see :class:`~robopaint_studio.retarget.jobs.RetargetSession`). ``max_width``: camera
    thumbnails are decoded at most this wide (px). ``proxy``: decode through the MJPEG proxies (fast random
    access for scrubbing; built once per stream in the background). ``state``: where the folder's review state
    lives (default: in the folder; ``--state-dir``: elsewhere, prepared by the caller). A folder whose state
    cannot be written is served read-only (:attr:`read_only_reason`): it browses and plays, and every change
    (review, sidecar edits, recordings) raises :class:`~..review.store.ReadOnlyStoreError` saying why.
    """


    # -- the folder -----------------------------------------------------------------------------------
    def refresh_catalog(self) -> list[EpisodeEntry]:
        """Rescan the folder (cached per file by size and mtime)."""
        entries = scan_folder(self.folder)
        with self._lock:
            self.entries = entries
        self._emit("catalog")
        return entries

    def episodes(self, *, status: str | None = None) -> list[tuple[EpisodeEntry, EpisodeReview]]:
        """The folder's episodes with their review, optionally only those with ``status``."""
        if status is not None and status not in STATUSES:
            raise ValueError(f"status must be one of {', '.join(STATUSES)}, not {status!r}")
        reviews = self.store.all()
        out = []
        for entry in self.entries:
            review = reviews.get(entry.path) or self.store.get(entry.path)
            if status is None or review.status == status:
                out.append((entry, review))
        return out

    def next_unreviewed(self) -> str | None:
        """The first unreviewed, readable DF-2 episode after the open one in folder order (wrapping)."""
        rows = [e.path for e, r in self.episodes(status="unreviewed") if e.ok and e.kind == "DF-2"]
        current = self.current.relative if self.current is not None else None
        rows = [p for p in rows if p != current]
        if not rows:
            return None
        later = [p for p in rows if current is None or p > current]
        return later[0] if later else rows[0]


    # -- opening --------------------------------------------------------------------------------------
    def open(self, relative: str) -> LoadedEpisode:
        """Open ``relative`` (a path under the folder): reader, sidecar (its extrinsics convention applied),
        retargeting session, overlay models, the preset chosen by the object's name. Blocking (the GUI calls
        it off its event loop); the previous episode is closed once the new one is ready."""
        t0 = time.perf_counter()
        path = resolve_inside(self.folder, relative)
        rel = path.relative_to(self.folder).as_posix()
        sidecar = EpisodeSidecar.load(path, state=self.state)
        episode = open_episode(path)  # the probe runs, so that "auto" stays available
        try:
            if sidecar.extrinsics_convention is not None:
                episode.set_extrinsics_convention(sidecar.extrinsics_convention)
            session = RetargetSession(episode, hand_urdf=self.hand_urdf, glove_urdf=self.glove_urdf)
            models = OverlayModels.for_session(episode, session)
        except BaseException:
            episode.close()
            raise
        objects = tuple(o.name for o in episode.objects)
        preset = preset_for_object(objects)
        loaded = LoadedEpisode(rel, path, episode, session, models, sidecar, objects, preset, time.perf_counter() - t0,
                               anomalies=tuple(episode_anomalies(episode)))  # fmt: skip
        preset_params = load_preset(preset)
        params, label = self._decided_params(rel, preset, preset_params)
        with self._lock:
            previous, self.current = self.current, loaded
            self._cancel_job()
            self.frame = 0
            self.params = params
            self.preset, self._preset_hash = label, preset_params.hash()
            self.series = None
            self.robot = None
            self.occlusion = None
            self._forget_physics()
            shown = [c.name for c in self.cameras() if has_video(loaded.episode, c)]
            self.cameras_shown = shown[:4]
        if previous is not None:
            previous.close()
        self._emit("episode", loaded)
        self.start_episode_solve()
        return loaded

    def _decided_params(
        self, relative: str, preset: str, preset_params: RetargetParams
    ) -> tuple[RetargetParams, str]:
        """The parameters an episode opens with: those its last decision was made under, when the store holds
        them (so a reviewer sees, and an export writes, what was approved), else its object's preset."""
        review = self.store.get(relative)
        if review.status_params is not None:
            try:
                return RetargetParams.from_dict(review.status_params), review.status_preset or preset
            except (TypeError, ValueError):
                pass  # from an older or newer parameter set: the preset, and the decision shows its hash
        return preset_params, preset


    # -- exports --------------------------------------------------------------------------------------
    def write_rerun(self, *, progress: Callable[[int, int], Any] | None = None) -> Path:
        """The open episode as a Rerun recording ``FOLDER/.robopaint/rerun/<stem>.rrd`` (``--state-dir DIR``:
        ``DIR/rerun/``; written atomically), with the DexH13 of the current parameters, and the robot, when the
        episode has been solved with them. Camera videos are re-encoded (``DEFAULT_VIDEO_MODE``)."""
        from ...logging import DEFAULT_VIDEO_MODE, log_episode

        ep = self._require()
        self._writable()
        out = self.state.rerun_dir / f"{ep.path.stem}.rrd"
        out.parent.mkdir(parents=True, exist_ok=True)
        solved = ep.session.cached(self.params)
        robot = self.robot if solved else None
        if robot is not None:  # its own MjData: the frame renderer poses the shared one meanwhile
            robot = robot.with_own_data()
        # re-encoded as `log` does by default, so the recording plays in a browser without HEVC
        result = log_episode(ep.path, out, solution=solved, robot=robot, progress=progress, video=DEFAULT_VIDEO_MODE)
        assert result is not None
        return result


    # -- shutdown -------------------------------------------------------------------------------------
    def close(self) -> None:
        with self._lock:
            self._cancel_job()
            if self._job is not None:
                self._job.wait(5.0)
            self.cancel_physics_check()
            if self._physics_job is not None:
                self._physics_job.wait(5.0)
            if self.current is not None:
                self.current.close()
                self.current = None
        self._pool.shutdown(wait=True)
        self.store.close()
