"""Episode browser: the folder's episodes with review status, length, task, objects, anomaly count and physics
check (sortable by its numbers); the full error of an unreadable file; and the export of the approved episodes,
with its plan shown before it starts."""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import viser

from ...review.store import STATUSES
from ..offered import Choice
from ..text import md_block, md_text, shorten

if TYPE_CHECKING:
    # viser 1.1.1 does not re-export the progress bar's handle type (what add_progress_bar returns)
    from viser._gui_handles import GuiProgressBarHandle

    from ...episode.catalog import EpisodeEntry
    from ...review.store import EpisodeReview
    from ..studio import PhysicsRow

__all__ = [
    "ALL",
    "PHYSICS_KEY",
    "SORTS",
    "EpisodeHandles",
    "EpisodesActions",
    "build_episodes",
    "episode_table",
    "fill_details",
    "fill_episodes",
    "selected_status",
    "short_name",
    "sort_rows",
]

ALL = "all"
NONE = "(none)"
#: the file name's tail every DF-2 episode shares, left out of the table to keep it narrow
_GLOVE_SUFFIX = "_glove.hdf5"
#: how the list can be ordered (physics: unchecked episodes last)
SORTS = ("folder order", "physics failures first", "contact error, worst first", "deviation, worst first")
#: what the short physics line of a checked episode says
PHYSICS_KEY = ("*sim*: physics check (✓ the grasp holds, ✗ it fails, ? could not run) · *ce*: contact error in"
               " the simulation, mean mm · *dev*: object deviation from the recording, max mm")  # fmt: skip


class EpisodesActions(Protocol):
    """What the episode browser's controls do (the workstation provides it)."""

    def report_refused(self, message: str) -> None: ...
    def show_export_plan_async(self) -> threading.Thread | None: ...
    def export_async(self) -> threading.Thread | None: ...
    def refresh_episode_list(self) -> None: ...
    def show_episode_details(self) -> None: ...
    def open_episode_async(self, relative: str, *, client: viser.ClientHandle | None = None) -> threading.Thread: ...
    def open_next_unreviewed(self, *, client: viser.ClientHandle | None = None) -> threading.Thread | None: ...
    def rescan(self) -> None: ...
    def write_rerun_async(self, *, client: viser.ClientHandle | None = None) -> threading.Thread: ...


@dataclass
class EpisodeHandles:
    status_filter: Choice
    episode: Choice
    open: viser.GuiButtonHandle
    next_unreviewed: viser.GuiButtonHandle
    refresh: viser.GuiButtonHandle
    rerun: viser.GuiButtonHandle
    sort: Choice
    table: viser.GuiMarkdownHandle
    details: viser.GuiMarkdownHandle
    export_format: Choice
    export_dir: viser.GuiTextHandle
    export_plan: viser.GuiButtonHandle
    export: viser.GuiButtonHandle
    export_progress: GuiProgressBarHandle
    export_status: viser.GuiMarkdownHandle


def short_name(path: str) -> str:
    return path[: -len(_GLOVE_SUFFIX)] if path.endswith(_GLOVE_SUFFIX) else path


def _physics_line(row: PhysicsRow) -> str:
    """The short physics line of a checked episode (see :data:`PHYSICS_KEY`)."""
    if row.success is None:
        return f"sim ? {md_text(shorten(row.error or 'not simulated', 50))}"
    ce = "–" if row.contact_error_mm is None else f"{row.contact_error_mm:.1f}"
    dev = "–" if row.deviation_max_mm is None else f"{row.deviation_max_mm:.0f}"
    return f"sim {'✓' if row.success else '✗'} · ce {ce} · dev {dev}"


def sort_rows(
    rows: list[tuple[EpisodeEntry, EpisodeReview]], physics: Mapping[str, PhysicsRow], by: str
) -> list[tuple[EpisodeEntry, EpisodeReview]]:
    """``rows`` ordered ``by`` one of :data:`SORTS` (stable: ties keep the folder's order; episodes without the
    number sorted on come last)."""
    if by not in SORTS:
        raise ValueError(f"sort must be one of {', '.join(SORTS)}, not {str(by)[:40]!r}")
    if by == SORTS[0]:
        return list(rows)

    def key(item: tuple[EpisodeEntry, EpisodeReview]) -> tuple[int, float]:
        row = physics.get(item[0].path)
        if row is None:
            return (2, 0.0)
        if by == SORTS[1]:  # failures, then those that could not run, then successes
            return ({False: 0, None: 1, True: 2}[row.success], -(row.deviation_max_mm or 0.0))
        value = row.contact_error_mm if by == SORTS[2] else row.deviation_max_mm
        return (1, 0.0) if value is None else (0, -value)

    return sorted(rows, key=key)


def episode_table(
    rows: list[tuple[EpisodeEntry, EpisodeReview]],
    *,
    current: str | None = None,
    physics: Mapping[str, PhysicsRow] | None = None,
) -> str:
    """``rows`` as a markdown list, two short lines per episode (name, review status, length, anomalies; then
    task and objects) and a third for a physics-checked one (``physics``: by path; the key above the list),
    so it never needs horizontal scrolling; every text from a file escaped; the open episode marked."""
    physics = physics or {}
    checked = any(entry.path in physics for entry, _ in rows)
    lines = [PHYSICS_KEY, ""] if checked else []
    for entry, review in rows:
        name = f"**{md_text(shorten(short_name(entry.path), 40))}**"
        mark = " (open)" if entry.path == current else ""
        if entry.error is not None:
            lines.append(f"- {name}{mark} · unreadable  \n  {md_text(shorten(entry.error, 60))} (select it to see why)")
            continue
        anomalies = {0: "no anomalies", 1: "1 anomaly"}.get(entry.anomalies, f"{entry.anomalies} anomalies")
        task = md_text(shorten(entry.task or entry.task_name or "no task", 40))
        objects = md_text(shorten(", ".join(entry.objects) or "no object", 30))
        row = physics.get(entry.path)
        sim = "" if row is None else f"  \n  {_physics_line(row)}"
        lines.append(f"- {name}{mark} · {md_text(review.status)} · {entry.duration_s:.1f} s · {anomalies}  \n"
                     f"  {task} · {objects}{sim}")  # fmt: skip
    return "\n".join(lines) or "No episodes."


def build_episodes(gui: viser.GuiApi, ws: EpisodesActions) -> EpisodeHandles:
    status_filter = Choice(gui.add_dropdown("Show", (ALL, *STATUSES), initial_value=ALL), on_refused=ws.report_refused)
    episode = Choice(gui.add_dropdown("Episode", (NONE,), initial_value=NONE), on_refused=ws.report_refused)
    open_ = gui.add_button("Open episode")
    next_unreviewed = gui.add_button("Next unreviewed episode (U)")
    refresh = gui.add_button("Rescan folder")
    rerun = gui.add_button("Write Rerun recording (.rrd)")
    sort = Choice(gui.add_dropdown("Sort by", SORTS, initial_value=SORTS[0]), on_refused=ws.report_refused)
    table = gui.add_markdown("")
    details = gui.add_markdown("")
    with gui.add_folder("Export approved episodes"):
        export_format = Choice(gui.add_dropdown("Format", ("lerobot", "df2r", "both"), initial_value="lerobot"),
                               on_refused=ws.report_refused)
        export_dir = gui.add_text("Into (folder name)", initial_value="robopaint_export")
        export_plan = gui.add_button("Show what will be exported")
        export = gui.add_button("Export")
        export_progress = gui.add_progress_bar(0.0, animated=False)
        export_status = gui.add_markdown("")
    h = EpisodeHandles(status_filter, episode, open_, next_unreviewed, refresh, rerun, sort, table, details,
                       export_format, export_dir, export_plan, export, export_progress, export_status)  # fmt: skip

    # viser runs a plain ``def`` callback in its thread pool and wants it to return None: the background
    # threads the actions start are not returned to it
    @export_plan.on_click
    def _(_: viser.GuiEvent[viser.GuiButtonHandle]) -> None:
        ws.show_export_plan_async()

    @export.on_click
    def _(_: viser.GuiEvent[viser.GuiButtonHandle]) -> None:
        ws.export_async()

    status_filter.on_update(lambda _: ws.refresh_episode_list())
    sort.on_update(lambda _: ws.refresh_episode_list())
    episode.on_update(lambda _: ws.show_episode_details())

    @open_.on_click
    def _(event: viser.GuiEvent[viser.GuiButtonHandle]) -> None:
        ws.open_episode_async(episode.value, client=event.client)

    @next_unreviewed.on_click
    def _(event: viser.GuiEvent[viser.GuiButtonHandle]) -> None:
        ws.open_next_unreviewed(client=event.client)

    refresh.on_click(lambda _: ws.rescan())

    @rerun.on_click
    def _(event: viser.GuiEvent[viser.GuiButtonHandle]) -> None:
        ws.write_rerun_async(client=event.client)

    return h


def selected_status(h: EpisodeHandles) -> str | None:
    """The review status the browser lists (None: every episode)."""
    return None if h.status_filter.value == ALL else h.status_filter.value


def fill_details(h: EpisodeHandles, entries: Sequence[EpisodeEntry]) -> None:
    """Under the table: the full error of the selected file (one of the folder's ``entries``) when it cannot
    be read."""
    entry = next((e for e in entries if e.path == h.episode.value), None)
    if entry is None or entry.error is None:
        h.details.content = ""
        return
    h.details.content = f"**{md_text(entry.path)} cannot be opened:**\n\n{md_block(entry.error)}"


def fill_episodes(
    h: EpisodeHandles,
    rows: list[tuple[EpisodeEntry, EpisodeReview]],
    *,
    current: str | None,
    entries: Sequence[EpisodeEntry],
    physics: Mapping[str, PhysicsRow] | None = None,
) -> None:
    """Refresh the dropdown and table from ``rows`` (the listed episodes with their reviews; ``current``: the
    open one; ``entries``: every file of the folder; ``physics``: the physics-checked ones' numbers by path),
    in the order the "Sort by" field asks, keeping the selection if listed. Unreadable files are listed too,
    so that their full error can be seen."""
    rows = sort_rows(rows, physics or {}, h.sort.value)
    options = tuple(e.path for e, _ in rows) or (NONE,)
    keep = h.episode.value if h.episode.value in options else (current if current in options else options[0])
    h.episode.options = options
    h.episode.value = keep
    h.table.content = episode_table(rows, current=current, physics=physics)
    fill_details(h, entries)
