"""The workstation's export of the folder's approved episodes: what it would write (the plan), and the
export itself in a worker thread with a progress bar (Episodes tab)."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import TYPE_CHECKING

from ..text import md_code, md_text
from .core import WorkstationCore

if TYPE_CHECKING:
    from ...export.run import ExportPlan, ExportReport

__all__ = ["ExportRunning", "plan_markdown"]


def plan_markdown(plan: ExportPlan) -> str:
    """An export plan for the Episodes tab, every name from a file escaped."""
    if not plan.episodes:
        return f"Nothing to export: no episode with status {md_text(plan.status)}."
    lines = [f"**Will export {len(plan.episodes) - len(plan.refused)} of {len(plan.episodes)} approved episodes:**"]
    for e in plan.episodes:
        if e.refused is not None:
            lines.append(f"- **refused** {md_text(e.path)}: {md_text(e.refused)}")
            continue
        views = ", ".join(md_text(v) for v in e.views) or "-"
        lines.append(f"- {md_text(e.path)}: params {md_code(e.params_hash)} ({md_text(e.preset)}), views {views}"
                     + (f"; warning: {md_text(e.warning)}" if e.warning else ""))  # fmt: skip
    return "\n".join(lines)


class ExportRunning(WorkstationCore):
    """The Episodes tab's export actions."""

    def _init_export(self) -> None:
        #: the last export's report and plan
        self.last_export: ExportReport | None = None
        self.last_plan: ExportPlan | None = None

    def _export_request(self) -> tuple[Path, str, list[str]] | None:
        """(output folder: a subfolder of the served folder, or of ``--state-dir``'s ``outputs/``; format, views)
        from the Episodes tab; None when invalid."""
        h = self.episodes
        name = h.export_dir.value.strip()
        where = "the served folder" if self.studio.state.root is None else md_code(self.studio.state.outputs)
        if not name or "/" in name or name.startswith("."):
            h.export_status.content = f"The export folder must be a plain folder name inside {where}."
            return None
        views = self.studio.cameras_shown[:2] if self.studio.current is not None else []
        return self.studio.state.outputs / name, h.export_format.value, views

    def show_export_plan_async(self) -> threading.Thread | None:
        """Say what an export would write (episodes, parameters and their preset, views), writing nothing."""
        request = self._export_request()
        if request is None:
            return None
        _, _, views = request

        def work() -> None:
            from ...export.run import plan_export  # imported on first use: the export is heavy and rare

            try:
                plan = plan_export(self.studio.folder, views=views, state=self.studio.state)
            except Exception as exc:  # noqa: BLE001 - reported, the server keeps running
                self._report(exc)
                return
            self.last_plan = plan
            self.episodes.export_status.content = plan_markdown(plan)

        t = threading.Thread(target=work, name="export-plan", daemon=True)
        t.start()
        return t

    def export_async(self) -> threading.Thread | None:
        """Export the folder's approved episodes (format and folder from the Episodes tab) in a worker
        thread, with a progress bar; the plan (what will be written) is shown before it starts."""
        request = self._export_request()
        if request is None:
            return None
        out, fmt, views = request
        h = self.episodes
        if self.studio.read_only_reason is not None:  # the export goes into the served folder, which refuses it
            h.export_status.content = (f"Cannot export here: {md_text(self.studio.read_only_reason)}; serve it with"
                                       " `--state-dir DIR` to export into `DIR/outputs/`, or run `robopaint-studio"
                                       " export FOLDER -o OUT`.")  # fmt: skip
            return None

        episodes = [0, 1]  # done, total
        # where each stage of one episode starts and ends on its share of the bar (painting is most of it)
        spans = {
            "precompute": (0.0, 0.05),
            "solve right": (0.05, 0.15),
            "solve left": (0.15, 0.25),
            "tactile + metrics right": (0.25, 0.3),
            "tactile + metrics left": (0.3, 0.35),
            "arm IK": (0.35, 1.0),
        }
        plan_text = [""]

        def progress(stage: str, done: int, total: int) -> None:
            if stage == "episodes":
                episodes[:] = [done, max(total, 1)]
                within = 0.0
            else:
                lo, hi = next((v for k, v in spans.items() if stage.startswith(k)), (0.0, 0.0))
                within = lo + (hi - lo) * done / max(total, 1)
                h.export_status.content = (
                    f"Episode {min(episodes[0] + 1, episodes[1])} of {episodes[1]}: {md_text(stage)}  \n{plan_text[0]}"
                )
            # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
            fraction = min(1.0, (episodes[0] + within) / episodes[1])
            h.export_progress.value = round(100.0 * fraction, 1)  # type: ignore[misc]

        def work() -> None:
            from ...export.run import export_episodes, plan_export

            try:
                plan = plan_export(self.studio.folder, views=views, state=self.studio.state)
                self.last_plan = plan
                plan_text[0] = plan_markdown(plan)
                h.export_status.content = f"Exporting to {md_code(out)} ...  \n{plan_text[0]}"
                report = export_episodes(self.studio.folder, out, format=fmt, plan=plan,  # type: ignore[arg-type]
                                         progress=progress)  # fmt: skip
            except Exception as exc:  # noqa: BLE001 - reported, the server keeps running
                self._report(exc)
                h.export_status.content = f"Export failed: {md_text(exc)}"
                return
            done = sum(1 for v in report.episodes.values() if v == "exported")
            skipped = sum(1 for v in report.episodes.values() if v == "skipped")
            failed = report.failed
            # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
            h.export_progress.value = 100.0  # type: ignore[misc]
            # a stopped export (a full disk, a pack that failed) says so first: the dataset was not replaced
            stopped = "" if report.stopped is None else f"**Export stopped:** {md_text(report.stopped)}  \n"
            h.export_status.content = (
                stopped
                + f"{done} exported, {skipped} already there, {len(failed)} failed into {md_code(out)}"
                + (f"  \nfailed: {', '.join(md_text(f) + ': ' + md_text(report.episodes[f]) for f in failed)}"
                   if failed else "")
                + f"  \n{plan_text[0]}"
            )  # fmt: skip
            self.last_export = report

        t = threading.Thread(target=work, name="export", daemon=True)
        t.start()
        return t

