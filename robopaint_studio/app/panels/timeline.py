"""Timeline: frame slider, play / pause, speed, step, jump to the next flagged frame; keyboard shortcuts."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser

if TYPE_CHECKING:
    from ..workstation import Workstation

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")


@dataclass
class TimelineHandles:
    frame: viser.GuiSliderHandle[int]
    time_label: viser.GuiMarkdownHandle
    play: viser.GuiButtonHandle
    speed: viser.GuiDropdownHandle[str]
    back: viser.GuiButtonHandle
    forward: viser.GuiButtonHandle
    next_flag: viser.GuiButtonHandle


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
    speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1x")
    back = gui.add_button("Step back")
    forward = gui.add_button("Step forward")
    next_flag = gui.add_button("Next flagged frame")
    h = TimelineHandles(frame, time_label, play, speed, back, forward, next_flag)

    frame.on_update(lambda _: ws.set_frame(int(frame.value), from_slider=True))
    play.on_click(lambda _: ws.toggle_play())
    speed.on_update(lambda _: ws.set_speed(float(speed.value.rstrip("x"))))
    back.on_click(lambda _: ws.step(-1))
    forward.on_click(lambda _: ws.step(+1))
    next_flag.on_click(lambda _: ws.jump_next_flag())

    # keyboard shortcuts (viser's command palette binds hotkeys)
    for label, key, fn in (
        ("Play / pause", "P", ws.toggle_play),
        ("Step forward", "L", lambda: ws.step(+1)),
        ("Step back", "J", lambda: ws.step(-1)),
        ("Next flagged frame", "N", ws.jump_next_flag),
        ("Flag this frame", "F", ws.flag_current),
        ("Approve episode", "A", lambda: ws.set_status("approved")),
    ):
        cmd = gui.add_command(label, hotkey=key)  # type: ignore[arg-type]
        cmd.on_trigger(lambda _, fn=fn: fn())
    return h
