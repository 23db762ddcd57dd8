"""The workstation's physics check: the Physics tab's actions (run, cancel, re-check after each edit, the ghost)
and what shows a check (its progress, its result and whether it is stale, the timeline's marks and plot, the
ghost in 3D, the episode list's columns)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from ...physics import PhysicsInputError, failure_frames
from ..panels.physics import fill_physics_job, fill_physics_plot, fill_physics_result
from ..text import md_text
from .review import ReviewDecisions

if TYPE_CHECKING:
    from ..studio import PhysicsJob

__all__ = ["PhysicsChecking"]

#: the check's progress bar moves at most this often (seconds), as the solve's does
PHYSICS_PROGRESS_PERIOD_S = 0.5


class PhysicsChecking(ReviewDecisions):
    """The Physics tab's actions and the studio's physics events (progress, a check ended, new parameters)."""

    def _init_physics(self) -> None:
        self.ghost = None
        self._physics_progress_at = 0.0

    def run_physics_check(self) -> None:
        """Check the open episode with the current parameters (a check under way is replaced)."""
        job = self.act(lambda s: s.start_physics_check())
        if job is not None:
            fill_physics_job(self.physics, job)

    def cancel_physics_check(self) -> None:
        self.studio.cancel_physics_check()

    def set_physics_auto(self, on: bool) -> None:
        """Re-check after each complete solve of new parameters (on, with a stale or no result: now too)."""
        try:
            self.studio.set_physics_auto(on)
        except Exception as exc:  # noqa: BLE001 - reported, the server keeps running
            self._report(exc)
        fill_physics_job(self.physics, self.studio.physics_job)

    def show_physics_ghost(self, on: bool) -> None:
        if self.ghost is not None:
            self.ghost.visible = on

    def jump_physics_mark(self, direction: int) -> None:
        """To the previous (``direction`` < 0) or next frame where the physics check shown fails (marked P)."""
        if self.studio.current is None:
            return
        target = self.studio.timeline_marks().step(self.studio.frame, direction, kinds=["physics"])
        if target is not None:
            self.set_frame(target)

    def _on_physics_progress(self, job: PhysicsJob) -> None:
        now = time.perf_counter()
        # every change of the page costs a repaint: a few a second is enough to see it move
        ep = self.studio.current
        if now - self._physics_progress_at < PHYSICS_PROGRESS_PERIOD_S or job is not self.studio.physics_job or (
                ep is None or job.relative != ep.relative):  # fmt: skip
            return
        self._physics_progress_at = now
        fill_physics_job(self.physics, job)

    def _on_physics(self, job: PhysicsJob) -> None:
        """A check ended: its result (or why it stopped), the marks, the plot, the ghost and the episode list."""
        ep = self.studio.current
        if job is self.studio.physics_job and ep is not None and job.relative == ep.relative:
            fill_physics_job(self.physics, job)  # (a check of the episode open before is not this one's)
        if job.error is not None:
            self._report(job.error)
        if job.run is None:
            return
        with self.server.atomic():
            self._refresh_physics()
            fill_physics_plot(self.physics_plot, self.studio.physics_run, self.studio.frame)
            if self.ghost is not None:
                self.ghost.show(self.studio.ghost_pose(self.studio.frame))
            self._refresh_marks()
        self.refresh_episode_list()

    def _refresh_physics(self) -> None:
        """The result shown, for which parameters, stale or not (pushed only when its text changes: this runs
        on every parameter edit)."""
        run = self.studio.physics_run
        try:
            physics_hash = self.studio.physics_params()[0].hash()
        except PhysicsInputError as exc:
            physics_hash = ""
            self.physics.status.content = f"**Bad physics parameters:** {md_text(exc)}"
        job = self.studio.physics_job
        if run is not None and self.studio.physics_auto and self.studio.physics_stale() and (job is None or job.done):
            waiting = "New parameters: the check runs again once the episode is solved."
            if self.physics.status.content != waiting:
                self.physics.status.content = waiting
        failures = {} if run is None else failure_frames(run.check, run.physics)
        fill_physics_result(self.physics, run, params_hash=self.studio.params.hash(), physics_hash=physics_hash,
                            failures=failures)  # fmt: skip
