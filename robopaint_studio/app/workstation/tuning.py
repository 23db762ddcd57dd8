"""The workstation's retargeting parameters: an edit re-solves the frame shown at once (the hand in the 3D
view follows), the camera images and the whole-episode solve once the edits pause; presets; the solve's
progress."""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING

from ...overlay.frame_geometry import frame_geometry, with_solution
from ...retarget.params import RetargetParams
from ...retarget.presets import list_presets, load_preset
from ..panels.tuning import fill_fields, params_from_fields
from ..text import md_code, md_text
from .core import WorkstationCore

if TYPE_CHECKING:
    from ...retarget.jobs import SolveHandle

__all__ = ["PROGRESS_PERIOD_S", "SOLVE_DELAY_S", "ParameterTuning"]

#: the camera images are redrawn and the episode re-solved once parameter edits have paused this long (s)
SOLVE_DELAY_S = 0.4
#: the episode solve's progress bar moves at most this often (seconds)
PROGRESS_PERIOD_S = 0.5


class ParameterTuning(WorkstationCore):
    """The Tuning tab's actions and the studio's solve events (progress, done)."""

    def _init_tuning(self) -> None:
        #: seconds from the last parameter edit to the updated hand in the 3D scene
        self.edit_latency = 0.0
        self._solve_timer = None
        self._progress_at = 0.0

    def on_param_edit(self, name: str) -> None:
        """A field changed: re-solve this frame now and the episode in the background."""
        if self._editing_fields or self.studio.current is None:
            return
        try:
            params = params_from_fields(self.tuning, self.studio.params)
        except (TypeError, ValueError) as exc:
            self._report(exc)
            return
        self.apply_params(params, fill=False)

    def apply_params(self, params: RetargetParams, *, fill: bool = True, preset: str | None = None) -> None:
        """Use ``params`` (``preset``: the preset they are): the hand at this frame is updated at once (3D),
        the images and the episode solve follow in the background."""
        if self.studio.current is None:
            return
        if fill:
            self._editing_fields = True
            try:
                fill_fields(self.tuning, params)
            finally:
                self._editing_fields = False
        t0 = time.perf_counter()
        solution = self.studio.set_params(params, solve_episode=False, preset=preset)
        ep = self.studio.current
        if self.scene is not None:
            last = self.last_view
            if last is not None and last.frame == self.studio.frame:
                geometry = with_solution(last.geometry, models=ep.models, solution=solution)
            else:
                geometry = frame_geometry(ep.episode, self.studio.frame, models=ep.models, solution=solution)
            self.scene.update(geometry, robot_only=True)
        self.edit_latency = time.perf_counter() - t0
        # the camera images (their DexH13 overlay) and the whole-episode re-solve wait until the edits pause:
        # sent at once, they and the solver's worker (and the arm IK after it) took the CPU and the browser's
        # next 3D frames from the new hand, which is what the person tuning looks at
        if self._solve_timer is not None:
            self._solve_timer.cancel()
        self._solve_timer = threading.Timer(SOLVE_DELAY_S, self._guarded(self._after_edits), args=(None,))
        self._solve_timer.daemon = True
        self._solve_timer.start()

    def _after_edits(self, _: None) -> None:
        self.renderer.submit(self.studio.frame)
        self.studio.start_episode_solve()

    def load_preset(self, name: str) -> None:
        self.apply_params(load_preset(name), preset=name)

    def save_preset(self, name: str) -> None:
        if not name:
            return
        try:
            path = self.studio.save_preset(name)
        except (ValueError, OSError) as exc:
            self._report(exc)
            return
        names = tuple(p.name for p in list_presets())
        self.tuning.preset.options = names
        self.tuning.preset.value = name
        self.tuning.status.content = f"Saved preset **{md_text(name)}** to {md_code(path)}"

    def _on_progress(self, progress: tuple[int, int]) -> None:
        done, total = progress
        now = time.perf_counter()
        # every change of the page costs a repaint; with software WebGL ten a second took the CPU the 3D view needs
        if done < total and now - self._progress_at < PROGRESS_PERIOD_S:
            return
        self._progress_at = now
        # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
        self.tuning.progress.value = 100.0 * done / max(total, 1)  # type: ignore[misc]

    def _on_solved(self, handle: SolveHandle) -> None:
        if handle.error is not None:
            self.tuning.status.content = f"Episode solve failed: {md_text(handle.error)}"
        elif handle.cancelled:
            return
        else:
            # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
            self.tuning.progress.value = 100.0  # type: ignore[misc]
            self.tuning.status.content = f"Episode solved in {handle.seconds:.2f} s (params `{handle.params_hash}`)"

