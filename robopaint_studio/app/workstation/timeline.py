"""The workstation's timeline: which frame is shown, stepping and jumping to marked frames, play / pause."""

from __future__ import annotations

from ..panels.timeline import fill_marks
from .core import WorkstationCore

__all__ = ["TimelineNavigation"]


class TimelineNavigation(WorkstationCore):
    """Showing a frame (the slider, the Review tab's frame field and the frame worker follow) and moving
    through the episode."""

    def set_frame(self, frame: int, *, from_slider: bool = False) -> None:
        if self.studio.current is None:
            return
        i = self.studio.set_frame(frame)
        if not from_slider and self.timeline.frame.value != i:
            # fires the slider callback, which lands here again (no-op); viser's ``value`` setter is not next to
            # its getter, so mypy takes it as read-only
            self.timeline.frame.value = i  # type: ignore[misc]
        if int(self.review.flag_frame.value) != i:
            # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
            self.review.flag_frame.value = i  # type: ignore[misc]
        self.renderer.submit(i)

    def go_to_frame(self, frame: int) -> None:
        """A frame typed in a field: shown, unless it is the one shown already."""
        if self.studio.current is not None and int(frame) != self.studio.frame:
            self.set_frame(int(frame))

    def step(self, delta: int) -> None:
        self.set_frame(self.studio.frame + delta)

    def jump_mark(self, direction: int) -> None:
        """To the previous (``direction`` < 0) or next marked frame of any kind (see :mod:`.marks`)."""
        if self.studio.current is None:
            return
        target = self.studio.timeline_marks().step(self.studio.frame, direction)
        if target is not None:
            self.set_frame(target)

    def _refresh_marks(self) -> None:
        if self.studio.current is not None:
            fill_marks(self.timeline, self.studio.timeline_marks())

    def jump_next_flag(self) -> None:
        if self.studio.current is None:
            return
        nxt = self.studio.next_flagged()
        if nxt is not None:
            self.set_frame(nxt)

    def toggle_play(self) -> None:
        if self.player.playing:
            self.player.stop()
            self.on_player_stopped()
        else:
            self.timeline.play.label = "Pause"
            self.player.start()

    def on_player_stopped(self) -> None:
        self.timeline.play.label = "Play"

    def set_speed(self, speed: float) -> None:
        self.player.speed = speed

    def flush(self, timeout: float = 30.0) -> bool:
        """Wait until the requested frame is rendered, a pending post-edit refresh included (tests, benchmarks)."""
        timer = self._solve_timer
        if timer is not None and timer.is_alive():
            timer.join(timeout)
        return self.renderer.flush(timeout)
