"""Review: approve / reject / needs work, tags, notes and per-frame flags (saved as they are made)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from ...review.store import EpisodeReview

if TYPE_CHECKING:
    from ..workstation import Workstation


@dataclass
class ReviewHandles:
    status: viser.GuiMarkdownHandle
    approve: viser.GuiButtonHandle
    reject: viser.GuiButtonHandle
    needs_work: viser.GuiButtonHandle
    tag: viser.GuiTextHandle
    add_tag: viser.GuiButtonHandle
    remove_tag: viser.GuiButtonHandle
    notes: viser.GuiTextHandle
    save_notes: viser.GuiButtonHandle
    flag_label: viser.GuiTextHandle
    flag: viser.GuiButtonHandle
    unflag: viser.GuiButtonHandle
    flags: viser.GuiMarkdownHandle


def build_review(gui: viser.GuiApi, ws: Workstation) -> ReviewHandles:
    status = gui.add_markdown("No episode open.")
    approve = gui.add_button("Approve", color="green")
    reject = gui.add_button("Reject", color="red")
    needs_work = gui.add_button("Needs work", color="yellow")
    tag = gui.add_text("Tag", initial_value="")
    add_tag = gui.add_button("Add tag")
    remove_tag = gui.add_button("Remove tag")
    notes = gui.add_text("Notes", initial_value="", multiline=True)
    save_notes = gui.add_button("Save notes")
    flag_label = gui.add_text("Flag label", initial_value="check")
    flag = gui.add_button("Flag this frame")
    unflag = gui.add_button("Clear flag on this frame")
    flags = gui.add_markdown("")
    h = ReviewHandles(status, approve, reject, needs_work, tag, add_tag, remove_tag, notes, save_notes, flag_label,
                      flag, unflag, flags)  # fmt: skip

    approve.on_click(lambda _: ws.set_status("approved"))
    reject.on_click(lambda _: ws.set_status("rejected"))
    needs_work.on_click(lambda _: ws.set_status("needs_work"))
    add_tag.on_click(lambda _: ws.act(lambda s: s.add_tag(tag.value.strip())) if tag.value.strip() else None)
    remove_tag.on_click(lambda _: ws.act(lambda s: s.remove_tag(tag.value.strip())) if tag.value.strip() else None)
    save_notes.on_click(lambda _: ws.act(lambda s: s.set_notes(notes.value)))
    flag.on_click(lambda _: ws.flag_current())
    unflag.on_click(lambda _: ws.act(lambda s: s.clear_flag()))
    return h


def fill_review(h: ReviewHandles, review: EpisodeReview | None) -> None:
    if review is None:
        h.status.content = "No episode open."
        h.flags.content = ""
        return
    who = f" by {review.updated_by} at {review.updated_at}" if review.updated_by else ""
    ph = f", params `{review.status_params_hash}`" if review.status_params_hash else ""
    tags = ", ".join(sorted(review.tags)) or "none"
    h.status.content = f"**{review.status}**{who}{ph}  \ntags: {tags}"
    if h.notes.value != review.notes:
        h.notes.value = review.notes
    flags = "\n".join(f"- frame {f.frame}: {f.label}" + (f" ({f.note})" if f.note else "") for f in review.flags)
    h.flags.content = flags or "No flagged frames."
