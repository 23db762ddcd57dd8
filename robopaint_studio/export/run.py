"""Exporting a folder's reviewed episodes: ``robopaint-studio export PATH -o OUT --format lerobot|df2r|both``.

Per episode (those whose review status matches, default "approved"): retarget with the preset of its object,
then
- DF-2R: ``OUT/df2r/<stem>_dh13.hdf5`` (the shared doc's layout; cameras carried over, copied or linked),
  with provenance (tool version, parameters and hash: the retargeting's own attributes) and the review
  record (``review_record`` root attribute, JSON);
- LeRobot: the hand replayed on the arm (IK), painted into the ``views`` at ``size``, appended to the dataset
  ``OUT/lerobot`` (v3.0 or v2.1) by :class:`~robopaint_studio.export.lerobot.LeRobotWriter`.
Both are resumable: a DF-2R file is written under a temporary name and renamed; an episode already in the
LeRobot manifest with the same source and parameters is skipped; a DF-2R file that exists is kept unless its
parameter hash differs.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import h5py

from ..episode import open_episode
from ..episode.catalog import scan_folder
from ..render.views import episode_views, find_view
from ..retarget.pipeline import df2r_path_for, resolve_params, retarget_episode, write_df2r
from ..review.sidecar import EpisodeSidecar
from ..review.store import STATUSES, EpisodeReview, ReviewStore
from .episode import nominal_fps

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
    lerobot_version: str = "v3.0",
    arm: str = "ur5",
    link_cameras: bool = False,
    progress: Progress | None = None,
) -> ExportReport:
    """Export the episodes of ``path`` (a folder, or one episode file: its folder's review store applies)
    whose review status is ``status`` (None: any). ``views``: cameras or virtual views painted into the
    LeRobot dataset (default: the first colour camera). ``fps``: must equal the episodes' rate when given
    (no resampling). A failing episode is reported and the export goes on with the next."""
    from .lerobot import LeRobotWriter

    src = Path(path).resolve()
    folder = src if src.is_dir() else src.parent
    only = None if src.is_dir() else src.name
    if status is not None and status not in STATUSES:
        raise ValueError(f"status must be one of {', '.join(STATUSES)} (or None for any), not {status!r}")
    out = Path(out)
    report = ExportReport()
    entries = [e for e in scan_folder(folder) if e.ok and e.kind == "DF-2" and (only is None or e.path == only)]
    with ReviewStore.open(folder) as store:
        chosen = [(e, store.get(e.path)) for e in entries]
    chosen = [(e, r) for e, r in chosen if status is None or r.status == status]
    writer = None
    if format in ("lerobot", "both"):
        report.lerobot = out / "lerobot"
    if format in ("df2r", "both"):
        report.df2r = out / "df2r"
    for k, (entry, review) in enumerate(chosen):
        if progress is not None:
            progress("episodes", k, len(chosen))
        try:
            file = folder / entry.path
            with open_episode(file) as episode:
                rate = nominal_fps(float(episode.fps))
                if fps is not None and abs(float(fps) - rate) > 1e-6:
                    raise ValueError(f"--fps {fps} differs from the episode's {rate:g} Hz (no resampling)")
                sidecar = EpisodeSidecar.load(file)
                if sidecar.extrinsics_convention is not None:
                    episode.set_extrinsics_convention(sidecar.extrinsics_convention)  # type: ignore[arg-type]
                result = None
                if report.df2r is not None:
                    target = report.df2r / df2r_path_for(file).name
                    params, preset = resolve_params([o.name for o in episode.objects])
                    if target.exists() and _df2r_hash(target) == params.hash():
                        report.episodes[entry.path] = "skipped"
                    else:
                        result = retarget_episode(episode, params=params, preset=preset, progress=progress)
                        write_df2r(result, episode, target, link_cameras=link_cameras,
                                   extra_attrs={"review_record": _review_json(review)})  # fmt: skip
                        report.episodes[entry.path] = "exported"
                if report.lerobot is not None:
                    if writer is None:
                        writer = LeRobotWriter(report.lerobot, fps=rate, codebase_version=lerobot_version)
                    state = _lerobot_episode(writer, episode, sidecar, review, file, result, views=views, size=size,
                                             arm=arm, progress=progress)  # fmt: skip
                    if report.episodes.get(entry.path) != "exported":
                        report.episodes[entry.path] = state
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


def _lerobot_episode(
    writer: Any,
    episode: Any,
    sidecar: EpisodeSidecar,
    review: EpisodeReview,
    file: Path,
    result: Any,
    *,
    views: Sequence[str],
    size: int,
    arm: str,
    progress: Progress | None,
) -> str:
    from ..render.episode_video import replay_hand, replay_on_robot
    from .episode import episode_data_from_playback

    if result is None:
        solution, playback = replay_on_robot(episode, sidecar, arm=arm, progress=progress)
        params_hash = next(iter(solution.values())).params_hash
    else:
        from ..overlay.frame_geometry import OverlayModels

        playback = replay_hand(episode, sidecar, result.hands, models=OverlayModels.for_episode(episode), arm=arm)
        params_hash = result.params_hash
    if not writer.needs_export(str(file), params_hash):
        return "skipped"
    all_views = episode_views(episode, sidecar)
    names = list(views) or [next(v.name for v in all_views if v.has_video)]
    chosen = [find_view(all_views, n, label=str(file)) for n in names]
    data = episode_data_from_playback(episode, playback, chosen, side=playback.scene.hand_side, size=(size, size))
    writer.add_episode(data, source=str(file), params_hash=params_hash, review=review)
    return "exported"
