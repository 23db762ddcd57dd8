"""What an export will write, decided before anything is: :func:`plan_export`.

Per episode (those whose review status matches, default "approved"): the parameters it is retargeted with,
those it was approved with (kept with the decision in the review store; ``params="preset"`` uses its object's
preset instead), and the views painted into a LeRobot dataset. An episode whose approved parameters are not
known, whose file cannot be read, whose views are missing, or whose anomalies would make the export write wrong
data is refused, with why. Every other file under the folder is accounted for in ``skipped`` with its reason
(another review status, not a DF-2 episode). The CLI prints the plan and the GUI shows it before the export
starts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, NamedTuple

from ..camera import Camera
from ..episode import Episode, open_episode
from ..episode.catalog import EpisodeEntry, FileMap, scan_folder, serial_map
from ..render.views import episode_views, find_view, has_video
from ..retarget.params import RetargetParams
from ..retarget.pipeline import resolve_params
from ..review.records import STATUSES, EpisodeReview
from ..review.sidecar import EpisodeSidecar
from ..review.state import StateDir
from ..review.store import open_store

__all__ = [
    "PARAMS_SOURCES",
    "ExportPlan",
    "ParamsSource",
    "PlannedEpisode",
    "SkippedInput",
    "plan_export",
    "select_views",
]

#: which parameters an approved episode is exported with: those of the decision, or its object's preset
ParamsSource = Literal["approved", "preset"]
PARAMS_SOURCES: tuple[str, ...] = ("approved", "preset")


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
    #: the episode's frames (of its reference clock), as the folder's listing read them (0: unreadable)
    frames: int = 0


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
    map_files: FileMap = serial_map,
) -> ExportPlan:
    """What an export of ``path`` (a folder, or one episode of it) will write: see :class:`ExportPlan`.
    ``views``: the views asked for (none: each episode's first colour camera), checked per episode. An episode
    with an anomaly that would make the export write wrong data (a stream ignored or without its layout, a clock
    that goes back, unusable calibration: :func:`~..episode.inspect.blocks_export`) is refused, unless
    ``accept_anomalies`` (then it is exported as the reader reads it, with a warning). ``map_files``: how the
    per-file work (describing the files, reading their views) runs: here, or a batch's Ray tasks."""
    if status is not None and status not in STATUSES:
        raise ValueError(f"status must be one of {', '.join(STATUSES)} (or None for any), not {status!r}")
    if params not in PARAMS_SOURCES:
        raise ValueError(f"params must be one of {', '.join(PARAMS_SOURCES)}, not {params!r}")
    src = Path(path).resolve()
    folder = src if src.is_dir() else src.parent
    only = None if src.is_dir() else src.name
    entries = [e for e in scan_folder(folder, map_files=map_files) if only is None or e.path == only]
    # the state is only read (read-only where it cannot be written: data on a read-only mount); ``state`` may
    # belong to a folder above this one (--state-dir), whose store keys are relative to it
    state = state if state is not None else StateDir(folder)
    with open_store(state) as store:
        chosen = [(e, store.get(state.relative(folder / e.path))) for e in entries]
    plan = ExportPlan(folder, status, params, state=state)
    wanted: list[tuple[EpisodeEntry, EpisodeReview, _ParamsChoice, str | None]] = []
    for entry, review in chosen:
        skipped = _skip_reason(entry, review, status)
        if skipped is not None:
            plan.skipped.append(skipped)
            continue
        if not entry.ok:  # its status is asked for, but it cannot be read: a failure, not a silent omission
            wanted.append((entry, review, _ParamsChoice(None, "", ""), f"unreadable: {entry.error}"))
            continue
        choice = _choose_params(review, entry.objects, params)
        refused = choice.refused
        if entry.blocking and refused is None:
            found = "; ".join(entry.blocking)
            if not accept_anomalies:
                refused = f"its data would be written wrong: {found} (--accept-anomalies exports it as read)"
            else:
                choice = choice._replace(warning="; ".join(w for w in (choice.warning, f"exported with {found}") if w))
        wanted.append((entry, review, choice, refused))
    # the views are read from each episode (opened again): by ``map_files``, as the listing was
    asked = [i for i, (_, _, _, refused) in enumerate(wanted) if refused is None]
    names = dict(zip(asked, map_files(_view_names, [(folder / wanted[i][0].path, tuple(views), state)
                                                     for i in asked]), strict=True))  # fmt: skip
    for i, (entry, review, choice, refused) in enumerate(wanted):
        if not entry.ok:
            plan.episodes.append(PlannedEpisode(entry.path, review.status, review, None, None, "", "",
                                                refused=refused, error=entry.error))
            continue  # fmt: skip
        views_found, views_error = names.get(i, ((), None))
        if refused is None and views_error is not None:
            refused = f"views: {views_error}"
        values = choice.params if refused is None else None
        plan.episodes.append(PlannedEpisode(
            entry.path, review.status, review, values, None if values is None else values.hash(), choice.preset,
            choice.source, views_found if refused is None else (), choice.warning, refused, frames=entry.frames,
        ))  # fmt: skip
    return plan


def _skip_reason(entry: EpisodeEntry, review: EpisodeReview, status: str | None) -> SkippedInput | None:
    """Why the export leaves ``entry`` (a catalog entry) out, None when it is to be exported."""
    if entry.ok and entry.kind != "DF-2":
        return SkippedInput(entry.path, f"a {entry.kind} file, not a DF-2 episode")
    if status is not None and review.status != status:
        unreadable = "" if entry.ok else f" (and unreadable: {entry.error})"
        return SkippedInput(entry.path, f"review status {review.status!r}{unreadable}", review.status)
    return None


def _view_names(item: tuple[Path, tuple[str, ...], StateDir | None]) -> tuple[tuple[str, ...], str | None]:
    """The views an episode's LeRobot export paints, or why they cannot be (a missing one: the message names
    those there are), for ``(file, names asked, state)``: a value either way, so one file's failure is its own."""
    file, names, state = item
    try:
        with open_episode(file) as episode:
            sidecar = EpisodeSidecar.load(file, state=state)
            return tuple(v.name for v in select_views(episode, sidecar, names, label=str(file))), None
    except (KeyError, OSError, ValueError) as exc:
        return (), str(exc.args[0] if isinstance(exc, KeyError) and exc.args else exc)


def select_views(episode: Episode, sidecar: EpisodeSidecar, names: Sequence[str], *, label: str) -> list[Camera]:
    """The views to paint, by name (none: the first colour camera with video); KeyError names what there is."""
    every = episode_views(episode, sidecar)
    names = list(names) or [next(v.name for v in every if has_video(episode, v))]
    return [find_view(every, n, label=label) for n in names]
