"""Timeline: frame slider with marks (flags, anomalies, out-of-reach and arm-occluded frames), play / pause,
speed, step, previous / next mark, next flagged frame; keyboard shortcuts."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

from ..marks import MARK_KINDS, TimelineMarks
from ..offered import Choice

if TYPE_CHECKING:
    from ..workstation import Workstation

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


class Player:
    """Advances the frame at the episode's rate times ``speed`` in a thread; frames the renderer cannot keep
    up with are skipped (it renders the newest requested), so playback keeps real time."""

    def __init__(self, ws: Workstation) -> None:
        self.ws = ws
        self.speed = 1.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def playing(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        if self.playing:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="player", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(2.0)
        self._thread = None

    def _run(self) -> None:
        ws = self.ws
        if ws.studio.current is None:
            return
        fps = ws.studio.current.episode.fps or 30.0
        t0, f0 = time.perf_counter(), ws.studio.frame
        n = ws.studio.current.n_frames
        while not self._stop.is_set():
            frame = f0 + int((time.perf_counter() - t0) * fps * self.speed)
            if frame >= n:
                ws.set_frame(n - 1)
                break
            if frame != ws.studio.frame:
                ws.set_frame(frame)
            self._stop.wait(0.5 / fps)
        ws.on_player_stopped()


def build_timeline(gui: viser.GuiApi, ws: Workstation) -> TimelineHandles:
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
        cmd.on_trigger(lambda _, fn=fn: fn())
    return h


def fill_marks(h: TimelineHandles, marks: TimelineMarks) -> None:
    """The slider's marks (first frame of each run, lettered by kind) and the legend with counts."""
    h.frame.marks = marks.slider_marks() or None
    counts = marks.counts()
    if not counts:
        h.marks.content = "No marked frames."
        return
    legend = (f"{MARK_KINDS[k][0]} {MARK_KINDS[k][1]} ({n})" for k, n in counts.items())
    h.marks.content = "marks: " + ", ".join(legend)
