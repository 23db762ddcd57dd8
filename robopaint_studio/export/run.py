"""Exporting a folder's reviewed episodes: ``robopaint-studio export PATH -o OUT --format lerobot|df2r|both``.

Per episode (those whose review status matches, default "approved"): retarget with the parameters it was
approved with (kept with the decision in the review store; ``params="preset"`` uses its object's preset
instead), then
- DF-2R: ``OUT/df2r/<stem>_dh13.hdf5`` (the shared doc's layout; cameras carried over, copied or linked),
  with provenance (tool version, parameters and hash: the retargeting's own attributes) and the review
  record (``review_record`` root attribute, JSON);
- LeRobot: the hand replayed on the arm (IK), painted into the ``views`` at ``size`` (fitted by ``fit``), with
  the per-pad totals of its synthesised DexH13 tactile signals, written by
  :class:`~robopaint_studio.export.lerobot.LeRobotWriter` as a one-episode dataset (a *shard*, v3.0 or v2.1) under
  ``OUT/.batch/shards``; at the end the plan's committed shards, sorted by source, are packed into ``OUT/lerobot``
  (v3.0: into files up to ``data_files_size_in_mb`` / ``video_files_size_in_mb``).
One retargeting (:func:`~robopaint_studio.retarget.pipeline.retarget_episode`) serves both formats. Each episode is
exported by :func:`~.shard_export.export_episode_shard` and the shards packed by
:func:`~.shard_export.pack_episode_shards`, as a ``batch`` on Ray does (its task calls the same function): the same
folder and options give byte-identical ``data/`` and ``meta/`` with either command.
The robot base, unless the episode's sidecar places it, is chosen for the views painted
(:func:`~robopaint_studio.render.base_choice.rank_robot_bases`: where the arm hides the least of the hand and the
objects); then, before anything of the episode is written, the arm's occlusion is measured in those views every
``OCCLUSION_STRIDE``-th frame (:mod:`.occlusion`): frames where it hides more than ``occlusion_threshold`` of the
hand or an object are flagged in the manifest and the report's warnings, and with ``refuse_occluded`` such an
episode fails instead of being written (the LeRobot steps: :mod:`.lerobot_episode`; the DF-2R ones: :mod:`.df2r`).
:func:`~.plan.plan_export` says, before anything is written, which episodes, parameters (hash and preset) and views
an export will write, and which it refuses (an approval whose parameters are not known): the CLI prints it and the
GUI shows it before it starts.
Both are resumable: a DF-2R file is written under a temporary name and renamed, and one that exists is kept unless
its parameter hash differs; a shard is committed by renaming its folder, and an episode whose shard is committed
with the same export hash is skipped (the shards are kept: a re-run only packs again). The pack replaces
``OUT/lerobot`` as a whole, so a killed export leaves the previous dataset (or none), never a partial one; an
export stopped by a failed write does not pack.

Every file under the folder is accounted for: in the plan (exported, or refused: unreadable, unknown
parameters), or skipped with its reason (another review status, not a DF-2 episode). An episode whose exported
values are not finite in some frames is refused (:mod:`.finite`), unless ``skip_bad_frames``. The outputs are
checked before any work (:func:`~.preflight.check_outputs`); a write that fails for the disk (full, quota,
read-only) stops the export at once with one line naming the output (:mod:`.outputs`), nothing partial left behind.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path

from ..render.background_choice import BackgroundChoice, check_background
from .episode import Fit, check_fit
from .episode_task import EpisodeExportOptions, Progress
from .finite import BadFramesError
from .lerobot import DATA_FILES_SIZE_IN_MB, VIDEO_FILES_SIZE_IN_MB, check_codebase_version
from .occlusion import OccludedEpisode
from .outputs import OutputError, write_failure, writing
from .plan import ExportPlan, ParamsSource, PlannedEpisode, plan_export
from .preflight import Format, check_outputs
from .shard_export import export_episode_shard, pack_episode_shards
from .workers import view_pool

__all__ = ["ExportReport", "Progress", "export_episodes"]


@dataclass
class ExportReport:
    """What an export did: per episode (path relative to the folder) ``"exported"``, ``"skipped"`` (already
    there) or ``"failed: ..."``; ``warnings`` per episode (those with any): the views where the arm hides too much
    of the hand or an object, and in which frames, and the frames dropped for non-finite values; the dataset and
    DF-2R folders; ``stopped``: why the export stopped before the end (a write failure: one line naming the
    output), None when it ran to the end."""

    episodes: dict[str, str] = field(default_factory=dict)
    warnings: dict[str, list[str]] = field(default_factory=dict)
    lerobot: Path | None = None
    df2r: Path | None = None
    stopped: str | None = None

    @property
    def failed(self) -> list[str]:
        return [k for k, v in self.episodes.items() if v.startswith("failed")]


def export_episodes(
    path: str | Path,
    out: str | Path,
    *,
    format: Format = "lerobot",
    status: str | None = "approved",
    views: Sequence[str] = (),
    params: ParamsSource = "approved",
    plan: ExportPlan | None = None,
    fps: float | None = None,
    size: int = 224,
    fit: Fit = "pad",
    lerobot_version: str = "v3.0",
    arm: str = "ur5",
    link_cameras: bool = False,
    occlusion_threshold: float = 0.3,
    refuse_occluded: bool = False,
    skip_bad_frames: bool = False,
    background: BackgroundChoice = "auto",
    overwrite: bool = False,
    accept_anomalies: bool = False,
    data_files_size_in_mb: float = DATA_FILES_SIZE_IN_MB,
    video_files_size_in_mb: float = VIDEO_FILES_SIZE_IN_MB,
    progress: Progress | None = None,
) -> ExportReport:
    """Export the episodes of ``path`` (a folder, or one episode file: its folder's review store applies)
    whose review status is ``status`` (None: any), each with the parameters it was approved with (``params``:
    "approved"; "preset" for its object's preset). ``plan``: the :func:`plan_export` of the same arguments
    when the caller already showed it. ``views``: cameras or virtual views painted into the LeRobot dataset
    (default: the first colour camera). ``fps``: must equal the episodes' rate when given (no resampling).
    ``size``: the square image side (px); ``fit``: how a view fills it (``pad``, ``crop``, ``stretch``:
    :mod:`robopaint_studio.export.episode`). ``occlusion_threshold``: the hidden fraction of the hand or an
    object over which a frame is flagged (manifest and ``report.warnings``); ``refuse_occluded``: an episode
    with flagged frames fails ("failed: occluded: ...") and nothing of it is written. ``skip_bad_frames``: an
    episode with non-finite values in some frames is exported without them (LeRobot; the DF-2R file keeps every
    frame, aligned with its cameras, and lists them in its ``bad_frames`` attribute) instead of being refused.
    ``background``: what the views are painted over (:mod:`~robopaint_studio.render.background_choice`).
    ``overwrite``: replace DF-2R files at the output paths that this program did not write. ``accept_anomalies``:
    see :func:`plan_export`. ``data_files_size_in_mb`` / ``video_files_size_in_mb``: v3.0's packing, as
    ``batch``'s (episodes per data file / per view's video file up to these sizes). A refused or failing
    episode is reported ("failed: ...") and the export goes on with the next; a failed write to the outputs (disk
    full, ...) stops it (``report.stopped``). Raises :class:`~.outputs.OutputError` before any work when the
    outputs cannot be written (see :func:`check_outputs`)."""
    check_fit(fit)
    if not 0.0 <= occlusion_threshold <= 1.0:
        raise ValueError(f"occlusion_threshold must be in [0, 1], not {occlusion_threshold}")
    if plan is None:
        plan = plan_export(path, status=status, views=views, params=params, accept_anomalies=accept_anomalies)
    folder = plan.folder
    out = Path(out)
    check_outputs(plan, out, format=format, lerobot_version=lerobot_version, overwrite=overwrite)
    report = ExportReport()
    pool: Executor | None = None
    if format in ("lerobot", "both"):
        report.lerobot = out / "lerobot"
    if format in ("df2r", "both"):
        report.df2r = out / "df2r"
    version = check_codebase_version(lerobot_version)
    options = EpisodeExportOptions(fps=fps, size=size, fit=fit, arm=str(arm), link_cameras=link_cameras,
                                   occlusion_threshold=occlusion_threshold, refuse_occluded=refuse_occluded,
                                   skip_bad_frames=skip_bad_frames,
                                   background=check_background(background))  # fmt: skip
    shards: dict[str, str] = {}  # episode key -> its committed shard, packed at the end

    def export_one(file: Path, planned: PlannedEpisode, workers: contextlib.ExitStack) -> str:
        """One episode in the formats asked for: ``exported`` or ``skipped`` (all there already)."""

        def plate_pool(n: int) -> Executor:
            nonlocal pool
            if pool is None:
                pool = workers.enter_context(view_pool(min(n, os.cpu_count() or 1)))
            return pool

        found: list[str] = []
        try:
            result = export_episode_shard(file=file, planned=planned, state=plan.state, out=out, options=options,
                                          lerobot_version=version, lerobot=report.lerobot is not None,
                                          df2r=report.df2r, plate_pool=plate_pool, warnings=found,
                                          progress=progress)  # fmt: skip
            if result.shard is not None:
                shards[planned.path] = result.shard
            return result.state
        finally:
            if found:
                report.warnings[planned.path] = found

    # the view workers: spawned for the first LeRobot episode, kept to the end, shut down whatever happens
    chosen = plan.episodes
    with contextlib.ExitStack() as workers:
        for k, planned in enumerate(chosen):
            if progress is not None:
                progress("episodes", k, len(chosen))
            if report.stopped is not None:
                report.episodes[planned.path] = "failed: not attempted (the export stopped)"
                continue
            if planned.refused is not None:
                why = planned.refused if planned.error is not None else f"refused: {planned.refused}"
                report.episodes[planned.path] = f"failed: {why}"
                continue
            try:
                report.episodes[planned.path] = export_one(folder / planned.path, planned, workers)
            except OccludedEpisode as exc:
                report.episodes[planned.path] = f"failed: occluded: {exc}"
            except BadFramesError as exc:
                report.episodes[planned.path] = f"failed: {exc}"
            except Exception as exc:  # noqa: BLE001 - one bad episode does not stop the export
                stop = _stop_reason(exc, out)
                report.episodes[planned.path] = f"failed: {stop or f'{type(exc).__name__}: {exc}'}"
                report.stopped = stop  # a full disk fails every later episode too: stop at the first
    if progress is not None:
        progress("episodes", len(chosen), len(chosen))
    if report.lerobot is not None and shards and report.stopped is None:
        _pack(report, out, shards, data_files_size_in_mb, video_files_size_in_mb, progress)
    return report


def _pack(report: ExportReport, out: Path, shards: dict[str, str], data_mb: float, video_mb: float,
          progress: Progress | None) -> None:  # fmt: skip
    """The episodes' shards packed into ``OUT/lerobot`` (replaced as a whole); a failure stops the export
    (``report.stopped``) and leaves the previous dataset, the shards kept for a re-run."""
    if progress is not None:
        progress("packing the dataset", 0, 1)
    try:
        with writing(out / "lerobot", "the LeRobot dataset"):
            pack_episode_shards(out=out, shards=shards, data_files_size_in_mb=data_mb, video_files_size_in_mb=video_mb)
    except Exception as exc:  # noqa: BLE001 - said in the report, as a failed write of an episode is
        report.stopped = _stop_reason(exc, out) or f"{out / 'lerobot'}: packing the dataset failed: {exc}"
        return
    if progress is not None:
        progress("packing the dataset", 1, 1)


def _stop_reason(exc: Exception, out: Path) -> str | None:
    """The one-line reason to stop the export when ``exc`` is a failed write to the outputs, else None."""
    if isinstance(exc, OutputError):
        return str(exc)
    failure = write_failure(exc)
    return None if failure is None else f"{out}: {os.strerror(failure.errno or 0).lower()} while writing the export"
