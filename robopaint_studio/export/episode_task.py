"""One episode of an export, in the formats asked for: :func:`export_episode`.

The one per-episode export: :func:`~.shard_export.export_episode_shard` calls it with a one-episode shard dataset
of the episode's own, for :func:`~.run.export_episodes` (``robopaint-studio export``, the GUI's export) and a
batch's Ray task (:mod:`robopaint_studio.batch.task`) alike. The caller gives the LeRobot writer (made from the
episode's rate, when the first episode says it) and the pool the views' clean plates are made in, so that each
keeps those across episodes or per task as suits it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..episode import Episode, open_episode
from ..physics import PhysicsInputError, attach_physics, check_physics
from ..render.background_choice import BackgroundChoice, view_background
from ..render.occlusion import measure_occlusion
from ..retarget.pipeline import RetargetResult, df2r_path_for, retarget_episode
from ..review.sidecar import EpisodeSidecar
from ..review.state import StateDir
from ..splat import find_splat_scene
from .df2r import df2r_params_hash, review_record_json
from .episode import Fit, nominal_fps, prepare_view
from .finite import BadFrames, BadFramesError, find_bad_frames, frame_runs
from .lerobot import LeRobotWriter
from .lerobot_episode import add_lerobot_episode, replay_on_arm, with_replay_bad_frames
from .occlusion import OCCLUSION_STRIDE, OccludedEpisode, occlusion_record, occlusion_warnings
from .outputs import check_space, estimate_df2r_bytes, write_df2r_isolated, writing
from .plan import PlannedEpisode, select_views

__all__ = ["EpisodeExportOptions", "EpisodeExportResult", "Progress", "check_rate", "export_episode"]

#: a progress callback: (stage, done, total); what it returns is ignored
Progress = Callable[[str, int, int], object]


@dataclass(frozen=True)
class EpisodeExportOptions:
    """How an episode is exported (see :func:`~.run.export_episodes`, whose arguments these are): ``fps`` (None:
    the episode's; no resampling), ``size`` (px, square) and ``fit`` of the painted views, the ``arm`` replayed,
    DF-2R cameras linked (``link_cameras``) or copied, the ``occlusion_threshold`` (fraction) over which a frame
    is flagged, ``refuse_occluded``, ``skip_bad_frames`` and the ``background`` the views are painted over
    (:mod:`~robopaint_studio.render.background_choice`)."""

    fps: float | None = None
    size: int = 224
    fit: Fit = "pad"
    arm: str = "ur5"
    link_cameras: bool = False
    occlusion_threshold: float = 0.3
    refuse_occluded: bool = False
    skip_bad_frames: bool = False
    background: BackgroundChoice = "auto"


@dataclass(frozen=True)
class EpisodeExportResult:
    """What :func:`export_episode` did: ``state`` "exported" or "skipped" (all there already), the episode's
    ``frames`` (source frames) and its LeRobot ``export_hash`` (None without a LeRobot output)."""

    state: str
    frames: int
    export_hash: str | None = None


def export_episode(
    *,
    file: Path,
    planned: PlannedEpisode,
    state: StateDir | None,
    options: EpisodeExportOptions,
    lerobot: Callable[[float], LeRobotWriter] | None,
    df2r: Path | None,
    plate_pool: Callable[[int], Executor] | None,
    warnings: list[str],
    progress: Progress | None = None,
) -> EpisodeExportResult:
    """Export the episode ``file`` as ``planned`` (its review, parameters and views): to the LeRobot dataset
    that ``lerobot(rate)`` gives (rate: the episode's nominal fps; None: no LeRobot output) and/or a DF-2R file
    in the folder ``df2r``. ``plate_pool(n)``: an executor to make the clean plates of ``n`` views in while this
    process retargets (None: made in the painting itself). ``warnings`` is appended to as they are found (the
    occlusion, the frames dropped, a physics check not run), so a failing episode keeps those found before.
    Raises :class:`OccludedEpisode`, :class:`BadFramesError` or the failure of a step; a failed write to the
    outputs is raised as it is (see :mod:`.outputs`)."""
    review, params, preset = planned.review, planned.params, planned.preset
    if params is None:
        raise ValueError(f"{file}: refused: {planned.refused}")
    with open_episode(file) as episode:
        rate = nominal_fps(float(episode.fps))
        check_rate(options, rate)
        sidecar = EpisodeSidecar.load(file, state=state)
        if sidecar.extrinsics_convention is not None:
            episode.set_extrinsics_convention(sidecar.extrinsics_convention)
        target = None if df2r is None else df2r / df2r_path_for(file).name
        df2r_done = target is None or (target.exists() and df2r_params_hash(target) == params.hash())
        if not df2r_done:
            assert target is not None
            # known before retargeting: a disk without room for it stops the export here, not half-way
            check_space(target, estimate_df2r_bytes(episode, link_cameras=options.link_cameras), "DF-2R file")
        writer = None if lerobot is None else lerobot(rate)
        export_hash = None if writer is None else writer.export_hash(params.hash())
        lerobot_done = writer is None or not writer.needs_export(str(file), params.hash())
        if writer is not None and lerobot_done:
            # already in the dataset: its warnings as measured when it was written
            kept = writer.manifest.find(str(file))
            warnings += [] if kept is None or not kept.occlusion else occlusion_warnings(kept.occlusion)
        if df2r_done and lerobot_done:
            return EpisodeExportResult("skipped", int(episode.n_frames), export_hash)
        painted = [] if lerobot_done else select_views(episode, sidecar, planned.views, label=str(file))
        has_scene = bool(painted) and find_splat_scene(file) is not None
        for v in painted:  # a background a view cannot have is refused before the minutes of retargeting
            view_background(options.background, view=v, has_splat_scene=has_scene)
        plates: list[Future] = []
        pool = None if not painted or plate_pool is None else plate_pool(len(painted))
        if pool is not None:
            # the clean plates are made in the workers while this process retargets and solves the arm
            convention = episode.extrinsics_convention
            plates = [pool.submit(prepare_view, file, v, (options.size, options.size), options.fit, convention,
                                  options.background) for v in painted]  # fmt: skip
        try:
            # one retargeting serves both formats
            result = retarget_episode(episode, params=params, preset=preset, progress=progress)
            physics, not_run = _physics_check(episode, result, progress)
            if not_run:
                warnings.append(f"physics check not run: {not_run}")
            bad = find_bad_frames(episode, result)
            if bad and not options.skip_bad_frames:
                raise BadFramesError(bad.describe(file))
            playback, record = None, None
            if writer is not None and not lerobot_done:
                # the replay and its occlusion first: a refused episode leaves nothing written
                _stage(progress, "robot base and arm IK", 0)
                playback = replay_on_arm(episode, sidecar, result, views=painted, arm=options.arm)
                bad = with_replay_bad_frames(bad, playback, file, options.skip_bad_frames)
                _stage(progress, "robot base and arm IK", 1)
                _stage(progress, "occlusion", 0)
                measured = measure_occlusion(playback, painted, stride=OCCLUSION_STRIDE)
                record = occlusion_record(measured, options.occlusion_threshold, stride=OCCLUSION_STRIDE)
                occluded = occlusion_warnings(record)
                warnings += occluded
                if options.refuse_occluded and occluded:
                    raise OccludedEpisode("; ".join(occluded))
                _stage(progress, "occlusion", 1)
            if bad:
                warnings.append(dropped_warning(bad, lerobot=lerobot is not None, df2r=df2r is not None))
            if not df2r_done:
                assert target is not None
                attrs = {"review_record": review_record_json(review)}
                if bad:
                    attrs["bad_frames"] = json.dumps(bad.to_json())
                # in a child process: HDF5 cannot close a file it failed to write (disk full) without crashing
                write_df2r_isolated(result, episode, target, link_cameras=options.link_cameras, extra_attrs=attrs)
            if writer is not None and playback is not None:
                _stage(progress, "painting and encoding", 0)
                with writing(writer.root, "the LeRobot dataset"):
                    add_lerobot_episode(writer, episode, playback, review, file, result, views=painted,
                                        size=options.size, fit=options.fit, background=options.background,
                                        plates=plates, executor=pool,
                                        occlusion=record, dropped=bad.frames, physics=physics)  # fmt: skip
                _stage(progress, "painting and encoding", 1)
        except BaseException:
            for f in plates:
                f.cancel()
            raise
        return EpisodeExportResult("exported", int(episode.n_frames), export_hash)


def check_rate(options: EpisodeExportOptions, rate: float) -> None:
    """ValueError unless ``options.fps`` (when given) is the episode's nominal ``rate`` (Hz): no resampling."""
    if options.fps is not None and abs(float(options.fps) - rate) > 1e-6:
        raise ValueError(f"--fps {options.fps} differs from the episode's {rate:g} Hz (no resampling)")


def _stage(progress: Progress | None, stage: str, done: int) -> None:
    if progress is not None:
        progress(stage, done, 1)


def _physics_check(
    episode: Episode, result: RetargetResult, progress: Progress | None
) -> tuple[dict[str, Any] | None, str]:
    """The physics check of ``result``, put into its DF-2R metrics: ``(its summary for the manifest, "")``, or
    ``(None, why it could not run)``."""
    try:
        on_step = None if progress is None else (lambda done, total: progress("physics check", done, total))
        check = check_physics(episode, result, progress=on_step)
    except PhysicsInputError as exc:
        return None, str(exc)
    attach_physics(result, check)
    return check.json_summary(), ""


def dropped_warning(bad: BadFrames, *, lerobot: bool, df2r: bool) -> str:
    """The warning for the ``bad`` frames left out of the LeRobot episode (or listed in the DF-2R file)."""
    what = "left out of the LeRobot episode" if lerobot else "listed in the DF-2R file"
    if lerobot and df2r:
        what += " (kept, and listed, in the DF-2R file)"
    n = len(bad.frames)
    return (f"{n} frame{'s' if n != 1 else ''} with non-finite values {what} (--skip-bad-frames): "
            f"{frame_runs(bad.frames)}: {bad.where()}")  # fmt: skip
