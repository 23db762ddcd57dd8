"""The studio's retargeting: new parameters re-solve the current frame at once and the episode in the
background (then the plots' series and the arm IK); presets load and save parameter sets."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...retarget import (
    FrameSolution,
    RetargetParams,
    SolveHandle,
    frame_errors,
    load_preset,
    save_preset,
)
from .frames import StudioFrames
from .records import LoadedEpisode, PlotSeries
from .robot import StudioRobot

__all__ = ["StudioRetargeting"]


class StudioRetargeting(StudioFrames, StudioRobot):
    """Parameters, the background episode solve and presets (emits ``solve_progress``, ``solved``, ``series``)."""

    def set_params(
        self, params: RetargetParams, *, solve_episode: bool = True, preset: str | None = None
    ) -> dict[str, FrameSolution]:
        """New parameters (``preset``: the name of the preset they are): the current frame is re-solved at once
        (returned); the whole episode is re-solved in the background (cancelling a solve still running) when
        ``solve_episode``."""
        with self._lock:
            self.params = params
            if preset is not None:
                self.preset, self._preset_hash = preset, params.hash()
            # the running episode solve (and the arm IK after it) is for parameters no longer shown: stopped
            # now, it does not take the CPU from this frame's solve and the browser drawing it
            self._cancel_job()
        sol = self.solution_at(self.frame)
        if solve_episode:
            self.start_episode_solve()
        return sol

    def start_episode_solve(self) -> SolveHandle:
        """Solve every frame with the current parameters in a background worker; emits ``solve_progress``,
        then ``solved`` and ``series`` (the plots' data) unless cancelled."""
        ep = self._require()
        params = self.params

        def progress(done: int, total: int) -> None:
            self._emit("solve_progress", (done, total))

        def done(handle: SolveHandle) -> None:
            if handle.error is not None or handle.cancelled:
                self._emit("solved", handle)
                return
            self._emit("solved", handle)
            if self.current is ep and self.params == params:
                series = self._series(ep, handle)
                with self._lock:
                    if self.current is ep and self.params == params:
                        self.series = series
                self._emit("series", series)
                self._episode_solved(ep, params)
                self.solve_robot(handle.result, should_stop=lambda: handle.cancel_requested)

        with self._lock:
            self._cancel_job()
            self._job = ep.session.start_episode_solve(params, progress, done)
            return self._job


    def _episode_solved(self, ep: LoadedEpisode, params: RetargetParams) -> None:
        """Every frame of ``ep`` is solved with ``params`` (the current ones): what follows a complete solve
        besides the plots and the arm (the physics part re-checks here); nothing by default."""

    def _series(self, ep: LoadedEpisode, handle: SolveHandle) -> PlotSeries:
        t = (ep.episode.timestamps_us - ep.episode.timestamps_us[0]) * 1e-6
        tips, contact, forces = {}, {}, {}
        for side, sol in handle.result.items():
            errors = frame_errors(ep.session, side, sol, handle.params)
            tips[side] = np.nanmean(errors.tip_pos_mm, axis=1)
            contact[side] = errors.contact_error_mm
            hand = ep.episode.hands[side]
            if hand.tactile_layout is not None:
                forces[side] = {name: pad.total for name, pad in hand.tactile().items()}
        return PlotSeries(handle.params_hash, t, tips, contact, forces)


    def load_preset(self, name: str) -> dict[str, FrameSolution]:
        return self.set_params(load_preset(name), preset=name)

    def save_preset(self, name: str, *, description: str = "") -> Path:
        path = save_preset(name, self.params, description=description)
        with self._lock:
            self.preset, self._preset_hash = name, self.params.hash()
        return path
