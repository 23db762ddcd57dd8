"""Episode browser: the folder's episodes with review status, duration, task, object and anomaly count."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from ...review.store import STATUSES

if TYPE_CHECKING:
    from ..workstation import Workstation

ALL = "all"


@dataclass
class EpisodeHandles:
    status_filter: viser.GuiDropdownHandle[str]
    episode: viser.GuiDropdownHandle[str]
    open: viser.GuiButtonHandle
    refresh: viser.GuiButtonHandle
    rerun: viser.GuiButtonHandle
    table: viser.GuiMarkdownHandle
    export_format: viser.GuiDropdownHandle[str]
    export_dir: viser.GuiTextHandle
    export: viser.GuiButtonHandle
    export_progress: viser.GuiProgressBarHandle
    export_status: viser.GuiMarkdownHandle


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def episode_table(ws: Workstation, status: str | None) -> tuple[list[str], str]:
    """(episode paths, a markdown table of them) for the status filter (None: all)."""
    rows = ws.studio.episodes(status=status)
    lines = ["| episode | status | s | task | object | anomalies |", "|---|---|---|---|---|---|"]
    for entry, review in rows:
        if entry.error is not None:
            lines.append(f"| {_cell(entry.path)} | unreadable | | {_cell(entry.error[:80])} | | |")
            continue
        lines.append(
            f"| {_cell(entry.path)} | {review.status} | {entry.duration_s:.1f} | {_cell(entry.task or entry.task_name)}"
            f" | {_cell(', '.join(entry.objects))} | {entry.anomalies} |"
        )
    if not rows:
        lines.append("| (none) | | | | | |")
    return [e.path for e, _ in rows if e.error is None], "\n".join(lines)


def build_episodes(gui: viser.GuiApi, ws: Workstation) -> EpisodeHandles:
    status_filter = gui.add_dropdown("Show", (ALL, *STATUSES), initial_value=ALL)
    episode = gui.add_dropdown("Episode", ("(none)",), initial_value="(none)")
    open_ = gui.add_button("Open episode")
    refresh = gui.add_button("Rescan folder")
    rerun = gui.add_button("Write Rerun recording (.rrd)")
    table = gui.add_markdown("")
    with gui.add_folder("Export approved episodes"):
        export_format = gui.add_dropdown("Format", ("lerobot", "df2r", "both"), initial_value="lerobot")
        export_dir = gui.add_text("Into (folder name)", initial_value="robopaint_export")
        export = gui.add_button("Export")
        export_progress = gui.add_progress_bar(0.0, animated=False)
        export_status = gui.add_markdown("")
    h = EpisodeHandles(status_filter, episode, open_, refresh, rerun, table, export_format, export_dir, export,
                       export_progress, export_status)  # fmt: skip
    export.on_click(lambda _: ws.export_async())

    status_filter.on_update(lambda _: ws.refresh_episode_list())
    open_.on_click(lambda event: ws.open_episode_async(episode.value, client=event.client))
    refresh.on_click(lambda _: ws.rescan())
    rerun.on_click(lambda event: ws.write_rerun_async(client=event.client))
    return h


def fill_episodes(h: EpisodeHandles, ws: Workstation) -> None:
    """Refresh the dropdown and table from the store and the catalog (keeps the selection if listed)."""
    status = None if h.status_filter.value == ALL else h.status_filter.value
    paths, table = episode_table(ws, status)
    current = ws.studio.current.relative if ws.studio.current is not None else None
    options = tuple(paths) or ("(none)",)
    keep = h.episode.value if h.episode.value in options else (current if current in options else options[0])
    h.episode.options = options
    h.episode.value = keep
    h.table.content = table
