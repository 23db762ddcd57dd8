"""Exporting a folder's reviewed episodes: ``robopaint-studio export PATH -o OUT --format lerobot|df2r|both``.

Per episode (those whose review status matches, default "approved"): retarget with the parameters it was
approved with (kept with the decision in the review store; ``params="preset"`` uses its object's preset
instead), then
- DF-2R: ``OUT/df2r/<stem>_dh13.hdf5`` (the shared doc's layout; cameras carried over, copied or linked),
  with provenance (tool version, parameters and hash: the retargeting's own attributes) and the review
  record (``review_record`` root attribute, JSON);
- LeRobot: the hand replayed on the arm (IK), painted into the ``views`` at ``size`` (fitted by ``fit``), with
  the per-pad totals of its synthesised DexH13 tactile signals, appended to the dataset ``OUT/lerobot`` (v3.0 or
  v2.1) by :class:`~robopaint_studio.export.lerobot.LeRobotWriter`.
One retargeting (:func:`~robopaint_studio.retarget.pipeline.retarget_episode`) serves both formats.
The robot base, unless the episode's sidecar places it, is chosen for the views painted
(:func:`~robopaint_studio.render.base_choice.rank_robot_bases`: where the arm hides the least of the hand and the
objects); then, before anything of the episode is written, the arm's occlusion is measured in those views every
``OCCLUSION_STRIDE``-th frame (:func:`~robopaint_studio.render.occlusion.measure_occlusion`): frames where it
hides more than ``occlusion_threshold`` of the hand or an object are flagged in the manifest and the report's
warnings, and with ``refuse_occluded`` such an episode fails instead of being written.
:func:`plan_export` says, before anything is written, which episodes, parameters (hash and preset) and views an
export will write, and which it refuses (an approval whose parameters are not known): the CLI prints it and the
GUI shows it before it starts.
Both are resumable: a DF-2R file is written under a temporary name and renamed; an episode already in the
LeRobot manifest with the same source and parameters is skipped; a DF-2R file that exists is kept unless its
parameter hash differs.

Every file under the folder is accounted for: in the plan (exported, or refused: unreadable, unknown
parameters), or skipped with its reason (another review status, not a DF-2 episode). An episode whose exported
values are not finite in some frames is refused (:mod:`.finite`), unless ``skip_bad_frames``. The outputs are
checked before any work (:func:`check_outputs`); a write that fails for the disk (full, quota, read-only) stops
the export at once with one line naming the output (:mod:`.outputs`), nothing partial left behind.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import h5py
import numpy as np

from ..camera import Camera
from ..episode import open_episode
from ..episode.catalog import scan_folder
from ..episode.tactile import decode_pad
from ..render.occlusion import OcclusionReport, flag_frames, measure_occlusion
from ..render.playback import RobotPlayback
from ..render.views import episode_views, find_view, has_video
from ..retarget.params import RetargetParams
from ..retarget.pipeline import RetargetResult, df2r_path_for, resolve_params, retarget_episode
from ..review.sidecar import EpisodeSidecar
from ..review.state import StateDir
from ..review.store import STATUSES, EpisodeReview, open_store
from .episode import Fit, check_fit, nominal_fps, prepare_view
from .finite import BadFrames, BadFramesError, find_bad_frames, frame_runs
from .lerobot import LeRobotWriter
from .manifest import MANIFEST_NAME, Manifest
from .outputs import (
    OutputError,
    check_file_target,
    check_folder,
    check_space,
    estimate_df2r_bytes,
    write_df2r_isolated,
    write_failure,
    writing,
)
from .workers import view_pool

__all__ = [
    "OCCLUSION_STRIDE",
    "ExportPlan",
    "ExportReport",
    "OccludedEpisode",
    "PlannedEpisode",
    "SkippedInput",
    "check_outputs",
    "export_episodes",
    "occlusion_record",
    "occlusion_warnings",
    "plan_export",
]

Format = Literal["lerobot", "df2r", "both"]
#: which parameters an approved episode is exported with: those of the decision, or its object's preset
ParamsSource = Literal["approved", "preset"]
PARAMS_SOURCES: tuple[str, ...] = ("approved", "preset")
Progress = Callable[[str, int, int], Any]
#: occlusion is measured every this many frames: at 30 fps 10 Hz, enough to catch the arm passing in front of the
#: hand, and at 5-7 ms a view and frame (two 160 px draws, CPU GL) about 0.3 s for the 5 s sample's view and 2 s
#: per view of a 30 s episode, beside the ~11 s a warm export of two such views takes (every frame: three times)
OCCLUSION_STRIDE = 3


class OccludedEpisode(Exception):
    """An episode refused by ``refuse_occluded``: the arm hides too much of the hand or an object in a view."""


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


@dataclass(frozen=True)
class PlannedEpisode:
    """One episode an export is asked to write: ``path`` (relative to the folder), its review ``status``, the
    ``params`` it will be retargeted with (their ``params_hash`` and ``preset``: the preset's name, with
    " (edited)" when the approved values differ from it), where they come from (``source``: "approved", the
    decision's own values, or "preset"), the ``views`` painted into a LeRobot dataset, a ``warning`` to show, and
    ``refused``: why it will not be exported (``params`` is then None); ``error``: why the file could not be
    read, when that is the refusal."""

    path: str
    status: str
    review: EpisodeReview
    params: RetargetParams | None
    params_hash: str | None
    preset: str
    source: str
    views: tuple[str, ...] = ()
    warning: str | None = None
    refused: str | None = None
    error: str | None = None


@dataclass(frozen=True)
class SkippedInput:
    """A file under the folder that the export leaves out, and why (``status``: its review status when that is
    the reason)."""

    path: str
    reason: str
    status: str | None = None


@dataclass
class ExportPlan:
    """What :func:`export_episodes` will do, decided before anything is written: ``episodes`` to export (or
    refused), and every other file under the folder in ``skipped``."""

    folder: Path
    status: str | None
    params_source: str
    episodes: list[PlannedEpisode] = field(default_factory=list)
    skipped: list[SkippedInput] = field(default_factory=list)
    #: where the folder's review store and sidecars are read (None: in the folder)
    state: StateDir | None = None

    @property
    def refused(self) -> list[PlannedEpisode]:
        return [e for e in self.episodes if e.refused is not None]

    def describe(self) -> str:
        """The plan as text: one line per episode (what, with which parameters and views), then the refusals."""
        wanted = "any status" if self.status is None else f"status {self.status!r}"
        lines = [f"{len(self.episodes)} episode(s) with {wanted} under {self.folder}:"]
        for e in self.episodes:
            if e.refused is not None:
                lines.append(f"  REFUSED  {e.path}: {e.refused}")
                continue
            views = ", ".join(e.views) or "-"
            lines.append(f"  {e.path}  params {e.params_hash} ({e.preset}; {e.source})  views {views}")
            if e.warning:
                lines.append(f"           warning: {e.warning}")
        lines += self.describe_skipped()
        return "\n".join(lines)

    def describe_skipped(self) -> list[str]:
        """One line per skipped file, except those of another review status: one line counting them by status."""
        lines = [f"  skipped  {s.path}: {s.reason}" for s in self.skipped if s.status is None]
        by_status: dict[str, int] = {}
        for s in self.skipped:
            if s.status is not None:
                by_status[s.status] = by_status.get(s.status, 0) + 1
        if by_status:
            counts = ", ".join(f"{k} {v}" for k, v in sorted(by_status.items()))
            lines.append(f"  skipped  {sum(by_status.values())} file(s) of another review status ({counts})")
        return lines


class _ParamsChoice(NamedTuple):
    """The parameters an episode is exported with (see :class:`PlannedEpisode`); ``params`` None: refused."""

    params: RetargetParams | None
    preset: str
    source: str
    warning: str | None = None
    refused: str | None = None


def _choose_params(review: EpisodeReview, objects: Sequence[str], source: str) -> _ParamsChoice:
    """The parameters of the decision (or, with ``source`` "preset", of the object's preset)."""
    preset_params, preset = resolve_params(objects)
    decided = review.status_params_hash
    if source == "preset":
        differs = decided is not None and decided != preset_params.hash()
        warning = f"decided with parameters {decided}; exported with its preset {preset!r}" if differs else None
        return _ParamsChoice(preset_params, preset, "preset", warning)
    if review.status_params is not None:
        try:
            params = RetargetParams.from_dict(review.status_params)
        except (TypeError, ValueError) as exc:
            return _ParamsChoice(None, preset, "approved", refused=f"the decision's parameters are unusable ({exc})")
        if decided is not None and params.hash() != decided:
            refused = f"the decision's parameters hash to {params.hash()}, not the approved {decided}"
            return _ParamsChoice(None, preset, "approved", refused=refused)
        return _ParamsChoice(params, review.status_preset or "approved values", "approved")
    if decided is None:
        return _ParamsChoice(preset_params, preset, "preset", "the decision recorded no parameters: its preset is used")
    if decided == preset_params.hash():
        return _ParamsChoice(preset_params, preset, "approved")
    refused = (
        f"approved with parameters {decided}, which the review store does not hold (decided before they were kept),"
        f" and its preset {preset!r} is {preset_params.hash()}: re-approve it in the workstation, or export with"
        " --params preset"
    )
    return _ParamsChoice(None, preset, "approved", refused=refused)


def plan_export(
    path: str | Path,
    *,
    status: str | None = "approved",
    views: Sequence[str] = (),
    params: ParamsSource = "approved",
    accept_anomalies: bool = False,
    state: StateDir | None = None,
) -> ExportPlan:
    """What an export of ``path`` (a folder, or one episode of it) will write: see :class:`ExportPlan`.
    ``views``: the views asked for (none: each episode's first colour camera), checked per episode. An episode
    with an anomaly that would make the export write wrong data (a stream ignored or without its layout, a clock
    that goes back, unusable calibration: :func:`~..episode.inspect.blocks_export`) is refused, unless
    ``accept_anomalies`` (then it is exported as the reader reads it, with a warning)."""
    if status is not None and status not in STATUSES:
        raise ValueError(f"status must be one of {', '.join(STATUSES)} (or None for any), not {status!r}")
    if params not in PARAMS_SOURCES:
        raise ValueError(f"params must be one of {', '.join(PARAMS_SOURCES)}, not {params!r}")
    src = Path(path).resolve()
    folder = src if src.is_dir() else src.parent
    only = None if src.is_dir() else src.name
    entries = [e for e in scan_folder(folder) if only is None or e.path == only]
    # the state is only read (read-only where it cannot be written: data on a read-only mount); ``state`` may
    # belong to a folder above this one (--state-dir), whose store keys are relative to it
    state = state if state is not None else StateDir(folder)
    with open_store(state) as store:
        chosen = [(e, store.get(state.relative(folder / e.path))) for e in entries]
    plan = ExportPlan(folder, status, params, state=state)
    for entry, review in chosen:
        skipped = _skip_reason(entry, review, status)
        if skipped is not None:
            plan.skipped.append(skipped)
            continue
        if not entry.ok:  # its status is asked for, but it cannot be read: a failure, not a silent omission
            plan.episodes.append(PlannedEpisode(entry.path, review.status, review, None, None, "", "",
                                                refused=f"unreadable: {entry.error}", error=entry.error))
            continue  # fmt: skip
        choice = _choose_params(review, entry.objects, params)
        names: tuple[str, ...] = ()
        refused = choice.refused
        if entry.blocking and refused is None:
            found = "; ".join(entry.blocking)
            if not accept_anomalies:
                refused = f"its data would be written wrong: {found} (--accept-anomalies exports it as read)"
            else:
                choice = choice._replace(warning="; ".join(w for w in (choice.warning, f"exported with {found}") if w))
        if refused is None:
            try:
                names = _view_names(folder / entry.path, views, state)
            except (KeyError, OSError, ValueError) as exc:
                refused = f"views: {exc.args[0] if isinstance(exc, KeyError) and exc.args else exc}"
        values = choice.params if refused is None else None
        plan.episodes.append(PlannedEpisode(
            entry.path, review.status, review, values, None if values is None else values.hash(), choice.preset,
            choice.source, names, choice.warning, refused,
        ))  # fmt: skip
    return plan


def _skip_reason(entry: Any, review: EpisodeReview, status: str | None) -> SkippedInput | None:
    """Why the export leaves ``entry`` (a catalog entry) out, None when it is to be exported."""
    if entry.ok and entry.kind != "DF-2":
        return SkippedInput(entry.path, f"a {entry.kind} file, not a DF-2 episode")
    if status is not None and review.status != status:
        unreadable = "" if entry.ok else f" (and unreadable: {entry.error})"
        return SkippedInput(entry.path, f"review status {review.status!r}{unreadable}", review.status)
    return None


def check_outputs(plan: ExportPlan, out: str | Path, *, format: Format, lerobot_version: str = "v3.0",
                  overwrite: bool = False) -> None:  # fmt: skip
    """Before any work: ``out`` and its ``lerobot`` / ``df2r`` folders are folders that can be written, an existing
    dataset there is one of ours (of ``lerobot_version``), and no planned DF-2R file is blocked by a folder or by a
    file this program did not write (``overwrite``: such a file is replaced). OutputError (one line) if not."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: not a folder (expected the export's output folder)")
    if format in ("lerobot", "both"):
        _check_dataset(check_folder(out / "lerobot", "LeRobot dataset"), lerobot_version)
    if format in ("df2r", "both"):
        folder = check_folder(out / "df2r", "DF-2R files")
        for e in plan.episodes:
            if e.refused is None:
                check_file_target(folder / df2r_path_for(plan.folder / e.path).name, "DF-2R file",
                                  overwrite=overwrite)  # fmt: skip


def _check_dataset(root: Path, version: str) -> None:
    """``root`` is empty or a LeRobot dataset this exporter wrote (its manifest, of ``version``)."""
    if not (root / MANIFEST_NAME).exists():
        names = {p.name for p in root.iterdir()}
        # a kill while the first episode was moved into place leaves its data/ and videos/, and our .export/
        ours = ".export" in names and names <= {".export", "data", "videos"}
        if names and not ours:
            raise OutputError(f"{root}: holds files not written by this exporter (no {MANIFEST_NAME}; e.g. "
                              f"{sorted(names - {'.export'})[0]}): not written into; choose another -o")  # fmt: skip
        return
    try:
        Manifest.load(root, version)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise OutputError(f"{root}: cannot resume this dataset: {exc}") from None


def _view_names(file: Path, names: Sequence[str], state: StateDir | None = None) -> tuple[str, ...]:
    """The views an episode's LeRobot export paints (KeyError naming those there are for a missing one)."""
    with open_episode(file) as episode:
        sidecar = EpisodeSidecar.load(file, state=state)
        return tuple(v.name for v in _views(episode, sidecar, names, label=str(file)))


def _review_json(review: EpisodeReview) -> str:
    return json.dumps(
        {
            "status": review.status,
            "tags": sorted(review.tags),
            "notes": review.notes,
            "flags": [{"frame": f.frame, "label": f.label, "note": f.note} for f in review.flags],
            "updated_by": review.updated_by,
            "updated_at": review.updated_at,
            "decided_by": review.status_by,
            "decided_at": review.status_at,
            "params_hash": review.status_params_hash,
            "preset": review.status_preset,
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
    overwrite: bool = False,
    accept_anomalies: bool = False,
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
    ``overwrite``: replace DF-2R files at the output paths that this program did not write. ``accept_anomalies``:
    see :func:`plan_export`. A refused or failing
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
    writer: LeRobotWriter | None = None
    pool: Executor | None = None
    if format in ("lerobot", "both"):
        report.lerobot = out / "lerobot"
    if format in ("df2r", "both"):
        report.df2r = out / "df2r"

    def export_one(file: Path, planned: PlannedEpisode, workers: contextlib.ExitStack) -> str:
        """One episode in the formats asked for: ``exported`` or ``skipped`` (all there already)."""
        nonlocal writer, pool
        review, params, preset = planned.review, planned.params, planned.preset
        assert params is not None
        with open_episode(file) as episode:
            rate = nominal_fps(float(episode.fps))
            if fps is not None and abs(float(fps) - rate) > 1e-6:
                raise ValueError(f"--fps {fps} differs from the episode's {rate:g} Hz (no resampling)")
            sidecar = EpisodeSidecar.load(file, state=plan.state)
            if sidecar.extrinsics_convention is not None:
                episode.set_extrinsics_convention(sidecar.extrinsics_convention)  # type: ignore[arg-type]
            target = None if report.df2r is None else report.df2r / df2r_path_for(file).name
            df2r_done = target is None or (target.exists() and _df2r_hash(target) == params.hash())
            if not df2r_done:
                assert target is not None
                # known before retargeting: a disk without room for it stops the export here, not half-way
                check_space(target, estimate_df2r_bytes(episode, link_cameras=link_cameras), "DF-2R file")
            if report.lerobot is not None and writer is None:
                content = {"views": list(views), "size": size, "fit": fit, "arm": str(arm)}
                with writing(report.lerobot, "the LeRobot dataset"):
                    writer = LeRobotWriter(report.lerobot, fps=rate, codebase_version=lerobot_version,
                                           content=content)  # fmt: skip
            lerobot_done = writer is None or not writer.needs_export(str(file), params.hash())
            if writer is not None and lerobot_done:
                # already in the dataset: its warnings as measured when it was written
                kept = writer.manifest.find(str(file))
                kept_warnings = [] if kept is None or not kept.occlusion else occlusion_warnings(kept.occlusion)
                if kept_warnings:
                    report.warnings[planned.path] = kept_warnings
            if df2r_done and lerobot_done:
                return "skipped"
            painted = [] if lerobot_done else _views(episode, sidecar, planned.views, label=str(file))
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
                bad = find_bad_frames(episode, result)
                if bad and not skip_bad_frames:
                    raise BadFramesError(bad.describe(file))
                playback, record = None, None
                if writer is not None and not lerobot_done:
                    # the replay and its occlusion first: a refused episode leaves nothing written
                    if progress is not None:
                        progress("robot base and arm IK", 0, 1)
                    playback = _replay(episode, sidecar, result, views=painted, arm=arm)
                    bad = _with_playback(bad, playback, file, skip_bad_frames)
                    if progress is not None:
                        progress("robot base and arm IK", 1, 1)
                        progress("occlusion", 0, 1)
                    measured = measure_occlusion(playback, painted, stride=OCCLUSION_STRIDE)
                    record = occlusion_record(measured, occlusion_threshold, stride=OCCLUSION_STRIDE)
                    warnings = occlusion_warnings(record)
                    if warnings:
                        report.warnings[planned.path] = warnings
                    if refuse_occluded and warnings:
                        raise OccludedEpisode("; ".join(warnings))
                    if progress is not None:
                        progress("occlusion", 1, 1)
                if bad:
                    report.warnings.setdefault(planned.path, []).append(_dropped_warning(bad, report))
                if not df2r_done:
                    assert target is not None
                    attrs = {"review_record": _review_json(review)}
                    if bad:
                        attrs["bad_frames"] = json.dumps(bad.to_json())
                    # in a child process: HDF5 cannot close a file it failed to write (disk full) without crashing
                    write_df2r_isolated(result, episode, target, link_cameras=link_cameras, extra_attrs=attrs)
                if writer is not None and playback is not None:
                    if progress is not None:
                        progress("painting and encoding", 0, 1)
                    with writing(writer.root, "the LeRobot dataset"):
                        _lerobot_episode(writer, episode, playback, review, file, result, views=painted, size=size,
                                         fit=fit, plates=plates, executor=pool, occlusion=record,
                                         dropped=bad.frames)  # fmt: skip
                    if progress is not None:
                        progress("painting and encoding", 1, 1)
            except BaseException:
                for f in plates:
                    f.cancel()
                raise
        return "exported"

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
    return report


def _stop_reason(exc: Exception, out: Path) -> str | None:
    """The one-line reason to stop the export when ``exc`` is a failed write to the outputs, else None."""
    if isinstance(exc, OutputError):
        return str(exc)
    failure = write_failure(exc)
    return None if failure is None else f"{out}: {os.strerror(failure.errno or 0).lower()} while writing the export"


def _with_playback(bad: BadFrames, playback: RobotPlayback, label: Any, skip: bool) -> BadFrames:
    """``bad`` with the frames where the replay on the arm (hand state, arm joints) is not finite; refused
    (BadFramesError) unless ``skip``."""
    more = bad.merged({"replayed wrist pose": np.asarray(playback.T_world_wrist),
                       "replayed hand joints": np.asarray(playback.q_hand), "arm joints": np.asarray(playback.arm.q)})
    if more.frames != bad.frames and not skip:  # fmt: skip
        raise BadFramesError(more.describe(label))
    return more


def _dropped_warning(bad: BadFrames, report: ExportReport) -> str:
    what = "left out of the LeRobot episode" if report.lerobot is not None else "listed in the DF-2R file"
    if report.lerobot is not None and report.df2r is not None:
        what += " (kept, and listed, in the DF-2R file)"
    n = len(bad.frames)
    return (f"{n} frame{'s' if n != 1 else ''} with non-finite values {what} (--skip-bad-frames): "
            f"{frame_runs(bad.frames)}: {bad.where()}")  # fmt: skip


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


def _views(episode: Any, sidecar: EpisodeSidecar, names: Sequence[str], *, label: str) -> list[Camera]:
    """The views to paint, by name (none: the first colour camera with video); KeyError names what there is."""
    every = episode_views(episode, sidecar)
    names = list(names) or [next(v.name for v in every if has_video(episode, v))]
    return [find_view(every, n, label=label) for n in names]


def _replay(episode: Any, sidecar: EpisodeSidecar, result: RetargetResult, *, views: list[Camera],
            arm: str) -> RobotPlayback:  # fmt: skip
    """The retargeted right hand (else the only one) replayed on ``arm``, based where the sidecar says, else where
    it hides the least of the hand and the objects in ``views`` (the views to be painted)."""
    from ..overlay.overlay_models import OverlayModels
    from ..render.episode_video import replay_hand

    models = OverlayModels.for_episode(episode)
    return replay_hand(episode, sidecar, result.hands, models=models, arm=arm, views=views)


def _finite(x: np.ndarray, how: Callable[[np.ndarray], Any]) -> float | None:
    """``how`` of the finite values of ``x`` rounded to 4 decimals (the manifest's JSON stays stable and short),
    None when there are none (never in view)."""
    x = x[np.isfinite(x)]
    return round(float(how(x)), 4) if len(x) else None


def occlusion_record(report: OcclusionReport, threshold: float, *, stride: int) -> dict[str, dict[str, Any]]:
    """The manifest's per-view occlusion record of ``report`` (see :mod:`.manifest`): hidden fractions and the
    frames over ``threshold`` (hand or an object) in that view."""
    out: dict[str, dict[str, Any]] = {}
    for k, name in enumerate(report.view_names):
        one = dataclasses.replace(report, view_names=(name,), hand_hidden=report.hand_hidden[k : k + 1],
                                  object_hidden=report.object_hidden[k : k + 1])  # fmt: skip
        hand, obj = report.hand_hidden[k], report.object_hidden[k]
        out[name] = {
            "hand_hidden_mean": _finite(hand, np.mean),
            "hand_hidden_max": _finite(hand, np.max),
            "object_hidden_max": _finite(obj, np.max),
            "flagged_frames": [int(f) for f in flag_frames(one, threshold)],
            "measured_frames": len(report.frames),
            "threshold": float(threshold),
            "stride": int(stride),
        }
    return out


def _runs(frames: Sequence[int], stride: int) -> str:
    """Frames measured every ``stride``-th as runs: ``40-52, 70``."""
    runs: list[list[int]] = []
    for f in frames:
        if runs and f - runs[-1][1] <= stride:
            runs[-1][1] = f
        else:
            runs.append([f, f])
    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in runs)


def occlusion_warnings(record: dict[str, dict[str, Any]]) -> list[str]:
    """One line per view of an :func:`occlusion_record` with flagged frames, e.g. ``"RGB_Camera0: the arm hides
    > 30 % of the hand or an object in 5 of 50 frames measured (every 3rd): 40-52"``."""
    out = []
    for name, r in record.items():
        flagged = r.get("flagged_frames") or []
        if not flagged:
            continue
        stride = int(r.get("stride", 1))
        every = "every frame" if stride == 1 else f"every {_ordinal(stride)}"
        of = f" of {r['measured_frames']}" if "measured_frames" in r else ""
        out.append(f"{name}: the arm hides > {100 * float(r['threshold']):g} % of the hand or an object in "
                   f"{len(flagged)}{of} frames measured ({every}): {_runs(flagged, stride)}")  # fmt: skip
    return out


def _ordinal(n: int) -> str:
    return f"{n}{'th' if 10 <= n % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(n % 10, 'th')}"


def _lerobot_episode(
    writer: LeRobotWriter,
    episode: Any,
    playback: RobotPlayback,
    review: EpisodeReview,
    file: Path,
    result: RetargetResult,
    *,
    views: list[Camera],
    size: int,
    fit: Fit,
    plates: Sequence[Future] = (),
    executor: Executor | None = None,
    occlusion: dict[str, dict[str, Any]] | None = None,
    dropped: Sequence[int] = (),
) -> None:
    """Paint ``views`` of ``playback`` (the replay of :func:`_replay`; in ``executor``'s workers, once their
    ``plates`` are made) and add the episode, with its ``occlusion`` record, less the ``dropped`` frames."""
    from .episode import episode_data_from_playback

    side = playback.scene.hand_side
    hand = result.hands[side]
    pads = hand.tactile_layout.pads
    tactile = np.stack([decode_pad(hand.tactile, p).total for p in pads], axis=1).astype(np.float32)
    keep = None
    if dropped:
        keep = np.setdiff1d(np.arange(playback.n_frames), np.asarray(dropped, dtype=np.int64))
        if not keep.size:
            raise BadFramesError(f"{file}: every frame has non-finite values: nothing left to export")
    data = episode_data_from_playback(episode, playback, views, side=side, size=(size, size), fit=fit,
                                      tactile=tactile, tactile_names=tuple(p.name for p in pads),
                                      keep=keep)  # fmt: skip
    for f in plates:
        f.result()
    writer.add_episode(data, source=str(file), params_hash=result.params_hash, review=review, executor=executor,
                       occlusion=occlusion, dropped_frames=[int(i) for i in dropped] or None)  # fmt: skip
