"""Exporting a folder's reviewed episodes: ``robopaint-studio export PATH -o OUT --format lerobot|df2r|both``.

Per episode (those whose review status matches, default "approved"): retarget with the preset of its object,
then
- DF-2R: ``OUT/df2r/<stem>_dh13.hdf5`` (the shared doc's layout; cameras carried over, copied or linked),
  with provenance (tool version, parameters and hash: the retargeting's own attributes) and the review
  record (``review_record`` root attribute, JSON);
- LeRobot: the hand replayed on the arm (IK), painted into the ``views`` at ``size`` (fitted by ``fit``), with
  the per-pad totals of its synthesised DexH13 tactile signals, appended to the dataset ``OUT/lerobot`` (v3.0 or
  v2.1) by :class:`~robopaint_studio.export.lerobot.LeRobotWriter`.
One retargeting (:func:`~robopaint_studio.retarget.pipeline.retarget_episode`) serves both formats.
Both are resumable: a DF-2R file is written under a temporary name and renamed; an episode already in the
LeRobot manifest with the same source and parameters is skipped; a DF-2R file that exists is kept unless its
parameter hash differs.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import h5py
import numpy as np

from ..episode import open_episode
from ..episode.catalog import scan_folder
from ..episode.tactile import decode_pad
from ..render.views import ViewInfo, episode_views, find_view
from ..retarget.pipeline import RetargetResult, df2r_path_for, resolve_params, retarget_episode, write_df2r
from ..review.sidecar import EpisodeSidecar
from ..review.store import STATUSES, EpisodeReview, ReviewStore
from .episode import Fit, check_fit, nominal_fps, prepare_view
from .lerobot import LeRobotWriter
from .workers import view_pool

__all__ = ["ExportReport", "export_episodes"]

Format = Literal["lerobot", "df2r", "both"]
Progress = Callable[[str, int, int], Any]


@dataclass
class ExportReport:
    """What an export did: per episode (path relative to the folder) ``"exported"``, ``"skipped"`` (already
    there) or ``"failed: ..."``; the dataset and DF-2R folders."""

    episodes: dict[str, str] = field(default_factory=dict)
    lerobot: Path | None = None
    df2r: Path | None = None

    @property
    def failed(self) -> list[str]:
        return [k for k, v in self.episodes.items() if v.startswith("failed")]


def _review_json(review: EpisodeReview) -> str:
    return json.dumps(
        {
            "status": review.status,
            "tags": sorted(review.tags),
            "notes": review.notes,
            "flags": [{"frame": f.frame, "label": f.label, "note": f.note} for f in review.flags],
            "updated_by": review.updated_by,
            "updated_at": review.updated_at,
            "params_hash": review.status_params_hash,
        },
        ensure_ascii=False,
    )


def export_episodes(
    path: str | Path,
    out: str | Path,
    *,
    format: Format = "lerobot",
    status: str | None = "approved",
    views: Sequence[str] = (),
    fps: float | None = None,
    size: int = 224,
    fit: Fit = "pad",
    lerobot_version: str = "v3.0",
    arm: str = "ur5",
    link_cameras: bool = False,
    progress: Progress | None = None,
) -> ExportReport:
    """Export the episodes of ``path`` (a folder, or one episode file: its folder's review store applies)
    whose review status is ``status`` (None: any). ``views``: cameras or virtual views painted into the
    LeRobot dataset (default: the first colour camera). ``fps``: must equal the episodes' rate when given
    (no resampling). ``size``: the square image side (px); ``fit``: how a view fills it (``pad``, ``crop``,
    ``stretch``: :mod:`robopaint_studio.export.episode`). A failing episode is reported and the export goes on
    with the next."""
    src = Path(path).resolve()
    folder = src if src.is_dir() else src.parent
    only = None if src.is_dir() else src.name
    check_fit(fit)
    if status is not None and status not in STATUSES:
        raise ValueError(f"status must be one of {', '.join(STATUSES)} (or None for any), not {status!r}")
    out = Path(out)
    report = ExportReport()
    entries = [e for e in scan_folder(folder) if e.ok and e.kind == "DF-2" and (only is None or e.path == only)]
    with ReviewStore.open(folder) as store:
        chosen = [(e, store.get(e.path)) for e in entries]
    chosen = [(e, r) for e, r in chosen if status is None or r.status == status]
    writer: LeRobotWriter | None = None
    pool: Executor | None = None
    if format in ("lerobot", "both"):
        report.lerobot = out / "lerobot"
    if format in ("df2r", "both"):
        report.df2r = out / "df2r"

    def export_one(file: Path, review: EpisodeReview, workers: contextlib.ExitStack) -> str:
        """One episode in the formats asked for: ``exported`` or ``skipped`` (all there already)."""
        nonlocal writer, pool
        with open_episode(file) as episode:
            rate = nominal_fps(float(episode.fps))
            if fps is not None and abs(float(fps) - rate) > 1e-6:
                raise ValueError(f"--fps {fps} differs from the episode's {rate:g} Hz (no resampling)")
            sidecar = EpisodeSidecar.load(file)
            if sidecar.extrinsics_convention is not None:
                episode.set_extrinsics_convention(sidecar.extrinsics_convention)  # type: ignore[arg-type]
            params, preset = resolve_params([o.name for o in episode.objects])
            target = None if report.df2r is None else report.df2r / df2r_path_for(file).name
            df2r_done = target is None or (target.exists() and _df2r_hash(target) == params.hash())
            if report.lerobot is not None and writer is None:
                content = {"views": list(views), "size": size, "fit": fit, "arm": str(arm)}
                writer = LeRobotWriter(report.lerobot, fps=rate, codebase_version=lerobot_version, content=content)
            lerobot_done = writer is None or not writer.needs_export(str(file), params.hash())
            if df2r_done and lerobot_done:
                return "skipped"
            painted = [] if lerobot_done else _views(episode, sidecar, views, label=str(file))
            plates: list[Future] = []
            if painted:
                if pool is None:
                    pool = workers.enter_context(view_pool(min(len(painted), os.cpu_count() or 1)))
                # the clean plates are made in the workers while this process retargets and solves the arm
                convention = episode.extrinsics_convention
                plates = [pool.submit(prepare_view, file, v, (size, size), fit, convention) for v in painted]
            try:
                # one retargeting serves both formats
                result = retarget_episode(episode, params=params, preset=preset, progress=progress)
                if not df2r_done:
                    assert target is not None
                    write_df2r(result, episode, target, link_cameras=link_cameras,
                               extra_attrs={"review_record": _review_json(review)})  # fmt: skip
                if writer is not None and not lerobot_done:
                    if progress is not None:
                        progress("arm IK, painting and encoding", 0, 1)
                    _lerobot_episode(writer, episode, sidecar, review, file, result, views=painted, size=size,
                                     fit=fit, arm=arm, plates=plates, executor=pool)  # fmt: skip
                    if progress is not None:
                        progress("arm IK, painting and encoding", 1, 1)
            except BaseException:
                for f in plates:
                    f.cancel()
                raise
        return "exported"

    # the view workers: spawned for the first LeRobot episode, kept to the end, shut down whatever happens
    with contextlib.ExitStack() as workers:
        for k, (entry, review) in enumerate(chosen):
            if progress is not None:
                progress("episodes", k, len(chosen))
            try:
                report.episodes[entry.path] = export_one(folder / entry.path, review, workers)
            except Exception as exc:  # noqa: BLE001 - one bad episode does not stop the export
                report.episodes[entry.path] = f"failed: {type(exc).__name__}: {exc}"
    if progress is not None:
        progress("episodes", len(chosen), len(chosen))
    return report


def _df2r_hash(path: Path) -> str | None:
    """The parameter hash of an existing DF-2R file, None when it cannot be read (it is then rewritten)."""
    try:
        with h5py.File(path, "r") as f:
            value = f.attrs.get("retarget_params_hash")
            if value is None:
                for item in f.values():
                    value = item.attrs.get("retarget_params_hash") if hasattr(item, "attrs") else None
                    if value is not None:
                        break
    except OSError:
        return None
    return None if value is None else str(value)


def _views(episode: Any, sidecar: EpisodeSidecar, names: Sequence[str], *, label: str) -> list[ViewInfo]:
    """The views to paint, by name (none: the first colour camera with video); KeyError names what there is."""
    every = episode_views(episode, sidecar)
    names = list(names) or [next(v.name for v in every if v.has_video)]
    return [find_view(every, n, label=label) for n in names]


def _lerobot_episode(
    writer: LeRobotWriter,
    episode: Any,
    sidecar: EpisodeSidecar,
    review: EpisodeReview,
    file: Path,
    result: RetargetResult,
    *,
    views: list[ViewInfo],
    size: int,
    fit: Fit,
    arm: str,
    plates: Sequence[Future] = (),
    executor: Executor | None = None,
) -> None:
    """Replay the retargeted right hand (else the only one) on ``arm``, paint ``views`` (in ``executor``'s
    workers, once their ``plates`` are made) and add the episode."""
    from ..overlay.frame_geometry import OverlayModels
    from ..render.episode_video import replay_hand
    from .episode import episode_data_from_playback

    playback = replay_hand(episode, sidecar, result.hands, models=OverlayModels.for_episode(episode), arm=arm)
    side = playback.scene.hand_side
    hand = result.hands[side]
    pads = hand.tactile_layout.pads
    tactile = np.stack([decode_pad(hand.tactile, p).total for p in pads], axis=1).astype(np.float32)
    data = episode_data_from_playback(episode, playback, views, side=side, size=(size, size), fit=fit,
                                      tactile=tactile, tactile_names=tuple(p.name for p in pads))  # fmt: skip
    for f in plates:
        f.result()
    writer.add_episode(data, source=str(file), params_hash=result.params_hash, review=review, executor=executor)
