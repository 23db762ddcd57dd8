"""Timeline: frame slider with marks (flags, anomalies, out-of-reach and arm-occluded frames), play / pause,
speed, step, previous / next mark, next flagged frame; keyboard shortcuts."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import viser
from viser._messages import GuiSliderMark  # private-api: viser 1.1.1 exports no type for a slider mark

from ..marks import MARK_KINDS, TimelineMarks
from ..offered import Choice

__all__ = ["SPEEDS", "TimelineActions", "TimelineHandles", "build_timeline", "fill_marks", "set_slider_marks",
           "shown_slider_marks"]

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")


@dataclass
class TimelineHandles:
    frame: viser.GuiSliderHandle[int]
    time_label: viser.GuiMarkdownHandle
    play: viser.GuiButtonHandle
    speed: Choice
    back: viser.GuiButtonHandle
    forward: viser.GuiButtonHandle
    next_flag: viser.GuiButtonHandle
    previous_mark: viser.GuiButtonHandle
    next_mark: viser.GuiButtonHandle
    marks: viser.GuiMarkdownHandle
    shared: viser.GuiMarkdownHandle


class TimelineActions(Protocol):
    """What the timeline's controls and keyboard shortcuts do (the workstation provides it)."""

    def report_refused(self, message: str) -> None: ...
    def set_frame(self, frame: int, *, from_slider: bool = False) -> None: ...
    def toggle_play(self) -> None: ...
    def set_speed(self, speed: float) -> None: ...
    def step(self, delta: int) -> None: ...
    def jump_next_flag(self) -> None: ...
    def jump_mark(self, direction: int) -> None: ...
    def flag_current(self) -> None: ...
    def set_status(self, status: str) -> None: ...
    def open_next_unreviewed(self, *, client: viser.ClientHandle | None = None) -> threading.Thread | None: ...


def build_timeline(gui: viser.GuiApi, ws: TimelineActions) -> TimelineHandles:
    frame = gui.add_slider("Frame", min=0, max=1, step=1, initial_value=0)
    time_label = gui.add_markdown("t = 0.00 s")
    play = gui.add_button("Play")
    speed = Choice(gui.add_dropdown("Speed", SPEEDS, initial_value="1x"), on_refused=ws.report_refused)
    back = gui.add_button("Step back")
    forward = gui.add_button("Step forward")
    next_flag = gui.add_button("Next flagged frame")
    previous_mark = gui.add_button("Previous mark")
    next_mark = gui.add_button("Next mark")
    marks = gui.add_markdown("")
    shared = gui.add_markdown("")
    h = TimelineHandles(frame, time_label, play, speed, back, forward, next_flag, previous_mark, next_mark, marks,
                        shared)  # fmt: skip

    frame.on_update(lambda _: ws.set_frame(int(frame.value), from_slider=True))
    play.on_click(lambda _: ws.toggle_play())
    speed.on_update(lambda _: ws.set_speed(float(speed.value.rstrip("x"))))
    back.on_click(lambda _: ws.step(-1))
    forward.on_click(lambda _: ws.step(+1))
    next_flag.on_click(lambda _: ws.jump_next_flag())
    previous_mark.on_click(lambda _: ws.jump_mark(-1))
    next_mark.on_click(lambda _: ws.jump_mark(+1))

    # keyboard shortcuts (viser's command palette binds hotkeys)
    for label, key, fn in (
        ("Play / pause", "P", ws.toggle_play),
        ("Step forward", "L", lambda: ws.step(+1)),
        ("Step back", "J", lambda: ws.step(-1)),
        ("Next flagged frame", "N", ws.jump_next_flag),
        ("Next mark", "M", lambda: ws.jump_mark(+1)),
        ("Previous mark", "B", lambda: ws.jump_mark(-1)),
        ("Flag this frame", "F", ws.flag_current),
        ("Approve episode", "A", lambda: ws.set_status("approved")),
        ("Reject episode", "R", lambda: ws.set_status("rejected")),
        ("Episode needs work", "W", lambda: ws.set_status("needs_work")),
        ("Next unreviewed episode", "U", lambda: ws.open_next_unreviewed()),
    ):
        cmd = gui.add_command(label, hotkey=key)  # type: ignore[arg-type]
        cmd.on_trigger(_triggering(fn))
    return h


def _triggering(fn: Callable[[], object]) -> Callable[[viser.CommandEvent], None]:
    """A command callback calling ``fn`` (bound now, not when the loop has moved on)."""

    def trigger(_: viser.CommandEvent) -> None:
        fn()

    return trigger


def fill_marks(h: TimelineHandles, marks: TimelineMarks) -> None:
    """The slider's marks (first frame of each run, lettered by kind) and the legend with counts."""
    set_slider_marks(h.frame, marks.slider_marks())
    counts = marks.counts()
    if not counts:
        h.marks.content = "No marked frames."
        return
    legend = (f"{MARK_KINDS[k][0]} {MARK_KINDS[k][1]} ({n})" for k, n in counts.items())
    h.marks.content = "marks: " + ", ".join(legend)


def set_slider_marks(slider: viser.GuiSliderHandle[int], marks: tuple[tuple[int, str], ...] | None) -> None:
    """Show ``marks`` ((frame, label) pairs; none: viser's default min / max labels) on ``slider`` in the page.

    viser 1.1.1 takes marks only in ``add_slider(marks=...)`` and keeps them in the slider's private ``_marks``
    prop; assigning that prop is what sends them to the browser (a public-looking ``slider.marks = ...`` only
    sets a Python attribute, and the page never showed the marks)."""
    value = tuple(GuiSliderMark(value=float(frame), label=label) for frame, label in marks) if marks else None
    slider._marks = value  # private-api: the slider's marks prop (see above)


def shown_slider_marks(slider: viser.GuiSliderHandle[int]) -> tuple[tuple[int, str], ...]:
    """The (frame, label) marks ``slider`` sends to the page (empty: viser's default labels)."""
    shown = slider._marks or ()  # private-api: the slider's marks prop
    return tuple((int(mark.value), mark.label or "") for mark in shown)
