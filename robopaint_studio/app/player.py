"""Playback of the open episode in real time: the timeline's play / pause."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from .studio import Studio

__all__ = ["Player"]


class Player:
    """Advances ``studio``'s frame at the episode's rate times ``speed`` in a thread, through ``set_frame``
    (which shows it); frames the renderer cannot keep up with are skipped (it renders the newest requested),
    so playback keeps real time. ``on_stopped()`` is called when playback ends by itself (the last frame)."""

    def __init__(self, studio: Studio, *, set_frame: Callable[[int], None], on_stopped: Callable[[], None]) -> None:
        self.studio = studio
        self.speed = 1.0
        self._set_frame = set_frame
        self._on_stopped = on_stopped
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
        studio = self.studio
        if studio.current is None:
            return
        fps = studio.current.episode.fps or 30.0
        t0, f0 = time.perf_counter(), studio.frame
        n = studio.current.n_frames
        while not self._stop.is_set():
            frame = f0 + int((time.perf_counter() - t0) * fps * self.speed)
            if frame >= n:
                self._set_frame(n - 1)
                break
            if frame != studio.frame:
                self._set_frame(frame)
            self._stop.wait(0.5 / fps)
        self._on_stopped()
