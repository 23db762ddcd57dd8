"""Review: approve / reject / needs work, tags, notes and per-frame flags (saved as they are made), the episode's
anomalies with jump-to-frame, and the next unreviewed episode — all reachable from the keyboard."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import viser

from ...episode.inspect import blocks_export
from ..offered import Choice
from ..text import md_code, md_text, shorten

if TYPE_CHECKING:
    from ...episode.errors import Anomaly
    from ...review.store import EpisodeReview

__all__ = [
    "NO_ANOMALY",
    "ReviewActions",
    "ReviewHandles",
    "anomaly_key",
    "build_review",
    "fill_anomalies",
    "fill_review",
]

NO_ANOMALY = "(none)"


class ReviewActions(Protocol):
    """What the Review tab's controls do (the workstation provides it)."""

    def report_refused(self, message: str) -> None: ...
    def set_status(self, status: str) -> None: ...
    def open_next_unreviewed(self, *, client: viser.ClientHandle | None = None) -> threading.Thread | None: ...
    def add_tag(self, tag: str) -> None: ...
    def remove_tag(self, tag: str) -> None: ...
    def set_notes(self, notes: str) -> None: ...
    def go_to_frame(self, frame: int) -> None: ...
    def flag_current(self) -> None: ...
    def clear_flag(self) -> None: ...
    def goto_anomaly(self, key: str) -> None: ...


@dataclass
class ReviewHandles:
    episode: viser.GuiMarkdownHandle
    status: viser.GuiMarkdownHandle
    approve: viser.GuiButtonHandle
    reject: viser.GuiButtonHandle
    needs_work: viser.GuiButtonHandle
    next_unreviewed: viser.GuiButtonHandle
    tag: viser.GuiTextHandle
    add_tag: viser.GuiButtonHandle
    remove_tag: viser.GuiButtonHandle
    notes: viser.GuiTextHandle
    save_notes: viser.GuiButtonHandle
    flag_frame: viser.GuiNumberHandle
    flag_label: viser.GuiTextHandle
    flag: viser.GuiButtonHandle
    unflag: viser.GuiButtonHandle
    flags: viser.GuiMarkdownHandle
    anomaly: Choice
    goto_anomaly: viser.GuiButtonHandle
    anomalies: viser.GuiMarkdownHandle


def build_review(gui: viser.GuiApi, ws: ReviewActions) -> ReviewHandles:
    episode = gui.add_markdown("No episode open.")
    status = gui.add_markdown("")
    approve = gui.add_button("Approve (A)", color="green")
    reject = gui.add_button("Reject (R)", color="red")
    needs_work = gui.add_button("Needs work (W)", color="yellow")
    next_unreviewed = gui.add_button("Next unreviewed episode (U)")
    tag = gui.add_text("Tag", initial_value="")
    add_tag = gui.add_button("Add tag")
    remove_tag = gui.add_button("Remove tag")
    notes = gui.add_text("Notes", initial_value="", multiline=True)
    save_notes = gui.add_button("Save notes")
    # the frame a flag goes on, shown and editable: a flag never lands on a frame the reviewer did not see
    flag_frame = gui.add_number("Flag on frame", initial_value=0, min=0, step=1)
    flag_label = gui.add_text("Flag label", initial_value="check")
    flag = gui.add_button("Flag this frame (F)")
    unflag = gui.add_button("Clear flag on this frame")
    flags = gui.add_markdown("")
    anomaly = Choice(gui.add_dropdown("Anomaly", (NO_ANOMALY,), initial_value=NO_ANOMALY), on_refused=ws.report_refused)
    goto_anomaly = gui.add_button("Go to its first frame")
    anomalies = gui.add_markdown("")
    h = ReviewHandles(episode, status, approve, reject, needs_work, next_unreviewed, tag, add_tag, remove_tag, notes,
                      save_notes, flag_frame, flag_label, flag, unflag, flags, anomaly, goto_anomaly,
                      anomalies)  # fmt: skip

    approve.on_click(lambda _: ws.set_status("approved"))
    reject.on_click(lambda _: ws.set_status("rejected"))
    needs_work.on_click(lambda _: ws.set_status("needs_work"))

    @next_unreviewed.on_click  # a plain def: viser wants None back, not the thread the action starts
    def _(event: viser.GuiEvent[viser.GuiButtonHandle]) -> None:
        ws.open_next_unreviewed(client=event.client)

    add_tag.on_click(lambda _: ws.add_tag(tag.value.strip()))
    remove_tag.on_click(lambda _: ws.remove_tag(tag.value.strip()))
    save_notes.on_click(lambda _: ws.set_notes(notes.value))
    flag_frame.on_update(lambda _: ws.go_to_frame(int(flag_frame.value)))
    flag.on_click(lambda _: ws.flag_current())
    unflag.on_click(lambda _: ws.clear_flag())
    goto_anomaly.on_click(lambda _: ws.goto_anomaly(anomaly.value))
    return h


def _who(by: str | None, at: str | None) -> str:
    return f"by {md_text(by)} at {md_text(at)}" if by else ""


def fill_review(h: ReviewHandles, review: EpisodeReview | None, *, title: str = "", task: str = "") -> None:
    """The review of the open episode (``title``: its path; ``task``: its instruction); text from the file or
    the store is escaped."""
    if review is None:
        h.episode.content = "No episode open."
        h.status.content = h.flags.content = ""
        return
    h.episode.content = f"**{md_text(title)}**" + (f"  \ntask: {md_text(task)}" if task else "")
    decided = ""
    if review.status != "unreviewed" or review.status_by:
        preset = f" ({md_text(review.status_preset)})" if review.status_preset else ""
        ph = f", params {md_code(review.status_params_hash)}{preset}" if review.status_params_hash else ""
        decided = f" {_who(review.status_by, review.status_at)}{ph}"
    edit = f"  \nlast edit {_who(review.updated_by, review.updated_at)}" if review.updated_by else ""
    tags = ", ".join(md_text(t) for t in sorted(review.tags)) or "none"
    h.status.content = f"**{md_text(review.status)}**{decided}{edit}  \ntags: {tags}"
    if h.notes.value != review.notes:
        # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
        h.notes.value = review.notes  # type: ignore[misc]
    flags = "\n".join(f"- frame {f.frame}: {md_text(f.label)}" + (f" ({md_text(f.note)})" if f.note else "")
                      for f in review.flags)  # fmt: skip
    h.flags.content = flags or "No flagged frames."


def anomaly_key(i: int, anomaly: Anomaly) -> str:
    """The dropdown entry of the ``i``-th anomaly (the server matches the choice back to it by this text)."""
    where = f" from frame {anomaly.frames[0]}" if anomaly.frames else ""
    return f"{i + 1}. {anomaly.kind}{where}"


def fill_anomalies(h: ReviewHandles, anomalies: tuple[Anomaly, ...]) -> None:
    options = tuple(anomaly_key(i, a) for i, a in enumerate(anomalies)) or (NO_ANOMALY,)
    h.anomaly.options = options
    if h.anomaly.value not in options:
        h.anomaly.value = options[0]
    if not anomalies:
        h.anomalies.content = "No anomalies found in this episode."
        return
    blocking = sum(blocks_export(a) for a in anomalies)
    lines = [f"**{len(anomalies)} anomalies** (the list `inspect` prints)"
             + (f"; **{blocking} keep this episode out of an export** (its data would be written wrong):"
                if blocking else ":")]  # fmt: skip
    lines += [f"{i + 1}. [{md_text(a.kind)}] {md_text(shorten(a.message, 160))}"
              + (" — **blocks export**" if blocks_export(a) else "") for i, a in enumerate(anomalies)]  # fmt: skip
    h.anomalies.content = "\n".join(lines)
