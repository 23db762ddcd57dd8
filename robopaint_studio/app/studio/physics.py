"""The studio's physics check: the open episode's retargeted DexH13 replayed with its object in MuJoCo
(:func:`~robopaint_studio.physics.check_physics`) in a worker thread, cancellable, with progress; optionally
re-run after every complete episode solve, so that a person tuning a preset sees whether the grasp now holds.

The hand is retargeted the way :func:`~robopaint_studio.retarget.retarget_episode` does it, through a second
:class:`~robopaint_studio.retarget.RetargetSession` of the open episode that shares the studio's solution cache:
an episode the studio has solved with these parameters is not solved again, and the check's own kinematics
never race the live solves of the slider. While the studio's episode solve of the same parameters runs, the
check waits for it rather than solve the episode twice.

Which physics parameters: the ``[physics]`` table of the preset the parameters came from (its name without
"(edited)"), the defaults when that preset has none or is not a preset file.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ...episode import estimate_table_pose
from ...physics import PhysicsCancelled, PhysicsInputError, PhysicsParams, check_physics, manipulated_hand
from ...physics import physics_params_for_preset as preset_physics
from ...retarget import (
    FrameSolution,
    RetargetCancelled,
    RetargetParams,
    RetargetSession,
    list_presets,
    retarget_episode,
)
from .physics_run import PhysicsJob, PhysicsRow, PhysicsRun, row_of_run, stored_physics_rows
from .records import LoadedEpisode
from .retargeting import StudioRetargeting

__all__ = ["EDITED_SUFFIX", "StudioPhysics"]

EDITED_SUFFIX = " (edited)"
#: finished runs kept per (episode, parameters, physics parameters): tuning back to a setting shows its result at once
RUNS_KEPT = 8


class StudioPhysics(StudioRetargeting):
    """The physics check of the open episode (emits ``physics_progress`` and ``physics``, both with the
    :class:`PhysicsJob`)."""

    def physics_params(self) -> tuple[PhysicsParams, str]:
        """The simulation parameters for the current preset and where they come from (for people), read once
        per preset while an episode is open (reading presets takes ~20 ms: too slow for every slider tick).
        :class:`PhysicsInputError` naming the file when the preset's ``[physics]`` table is bad."""
        name = self.preset.removesuffix(EDITED_SUFFIX)
        known = self._physics_params_of.get(name)
        if known is None:
            if name not in {p.name for p in list_presets()}:
                known = PhysicsParams(), "the defaults (not a preset file)"
            else:
                known = preset_physics(name), f"preset {name}'s [physics] table over the defaults"
            self._physics_params_of[name] = known
        return known

    @property
    def physics_job(self) -> PhysicsJob | None:
        """The check under way or last run (None: none started since the episode was opened)."""
        return self._physics_job

    def physics_stale(self) -> bool:
        """The check shown was run with other retargeting or physics parameters than the current ones."""
        run = self.physics_run
        if run is None:
            return False
        try:
            physics_hash = self.physics_params()[0].hash()
        except PhysicsInputError:
            physics_hash = ""
        return run.params_hash != self.params.hash() or run.physics_hash != physics_hash

    def start_physics_check(self) -> PhysicsJob:
        """Check the open episode with the current parameters in a worker thread (cancelling a check still
        running; it starts once that one has stopped). Emits ``physics_progress`` while it runs and ``physics``
        when it ends; a finished check becomes :attr:`physics_run` when the episode is still open."""
        ep = self._require()
        physics, source = self.physics_params()
        with self._lock:
            params, preset = self.params, self.preset_label()
            previous = self._physics_job
            job = PhysicsJob(ep.relative, params.hash(), physics.hash(), preset)
            self._physics_job = job
        if previous is not None:
            previous.cancel()
        job.start(lambda: self._physics_worker(job, previous, ep, params, physics, source))
        return job

    def cancel_physics_check(self) -> None:
        """Stop the check under way, if any (it ends as cancelled; the result shown stays)."""
        job = self._physics_job
        if job is not None and not job.done:
            job.cancel()

    def set_physics_auto(self, on: bool) -> None:
        """Re-check after every complete episode solve (on: at once too, when the result shown is stale)."""
        self.physics_auto = bool(on)
        job = self._physics_job
        running = job is not None and not job.done
        if on and self.current is not None and not running and (self.physics_run is None or self.physics_stale()):
            solved = self.current.session.cached(self.params) is not None
            if solved:  # else the solve under way starts it
                self.start_physics_check()

    def set_params(
        self, params: RetargetParams, *, solve_episode: bool = True, preset: str | None = None
    ) -> dict[str, FrameSolution]:
        """As :meth:`StudioRetargeting.set_params`, then emits ``params`` (the check shown may now be stale);
        with re-checking on, a check still running for the old parameters is stopped (the solve of the new ones
        starts the next)."""
        solution = super().set_params(params, solve_episode=solve_episode, preset=preset)
        if self.physics_auto:
            self.cancel_physics_check()
        self._emit("params", params)
        return solution

    def _episode_solved(self, ep: LoadedEpisode, params: RetargetParams) -> None:
        if self.physics_auto and self.current is ep and self.params == params:
            self.start_physics_check()

    def ghost_pose(self, frame: int) -> tuple[str, np.ndarray] | None:
        """``(object name, T_world_obj (4, 4))`` of the simulated object at ``frame`` in the check shown; None
        without a check of the open episode or before the simulation starts."""
        run, ep = self.physics_run, self.current
        if run is None or ep is None or run.relative != ep.relative:
            return None
        T = run.check.T_world_obj_sim
        if not 0 <= frame < len(T) or not np.isfinite(T[frame]).all():
            return None
        return run.check.object_name, T[frame]

    def physics_rows(self) -> dict[str, PhysicsRow]:
        """``{episode: PhysicsRow}`` for the episode list: the review store's checks (``robopaint-studio
        check``), overridden by the checks run in this session (newer)."""
        rows = stored_physics_rows(self.store)
        rows.update({rel: row_of_run(run) for rel, run in self._physics_results.items()})
        return rows

    # -- the worker -------------------------------------------------------------------------------------
    def _physics_worker(self, job: PhysicsJob, previous: PhysicsJob | None, ep: LoadedEpisode,
                        params: RetargetParams, physics: PhysicsParams, source: str) -> None:  # fmt: skip
        try:
            if previous is not None:
                previous.wait()  # one check at a time: they would share the CPU and the episode reader
            run = self._physics_runs.get((ep.relative, job.params_hash, job.physics_hash))
            if run is None:
                run = self._run_check(job, ep, params, physics, source)
        except (PhysicsCancelled, RetargetCancelled):
            job.finish(cancelled=True)
        except Exception as exc:  # noqa: BLE001 - reported on the job (and by the GUI), never lost in the thread
            job.finish(error=exc)
        else:
            with self._lock:
                self._physics_runs[(ep.relative, job.params_hash, job.physics_hash)] = run
                while len(self._physics_runs) > RUNS_KEPT:
                    self._physics_runs.pop(next(iter(self._physics_runs)))
                self._physics_results[ep.relative] = run
                if self.current is ep:
                    self.physics_run = run
            job.finish(run=run)
        self._emit("physics", job)

    def _run_check(self, job: PhysicsJob, ep: LoadedEpisode, params: RetargetParams, physics: PhysicsParams,
                   source: str) -> PhysicsRun:  # fmt: skip
        t0 = time.perf_counter()
        stop = self._stopper(job, ep)
        self._progress(job, "retarget", 0, ep.n_frames)
        studio_solve = self.job
        if studio_solve is not None and studio_solve.params_hash == job.params_hash:
            while not studio_solve.wait(0.1):  # the studio is solving these parameters: its solution is shared
                if stop():
                    raise PhysicsCancelled("physics check cancelled while the episode was being solved")
        session = self._physics_session(ep)
        result = retarget_episode(
            ep.episode, params=params, preset=job.preset, session=session, cancel=stop,
            progress=lambda stage, done, _: self._retarget_progress(job, session.sides, ep.n_frames, stage, done),
        )  # fmt: skip
        side = manipulated_hand(result)
        hand_urdf = session.hand_urdfs.get(side)
        check = check_physics(
            ep.episode, result, params=physics, side=side, T_world_table=self.table_pose_of(ep),
            hand_urdf=None if hand_urdf in (None, "bundled") else hand_urdf, cancel=stop,
            progress=lambda done, total: self._progress(job, "simulate", done, total),
        )  # fmt: skip
        return PhysicsRun(ep.relative, job.params_hash, job.preset, physics, source, check, time.perf_counter() - t0)

    def _stopper(self, job: PhysicsJob, ep: LoadedEpisode) -> Callable[[], bool]:
        """The cancel flag the solver and the replay poll: cancelled, or the episode is no longer open."""
        return lambda: job.cancel_requested or self.current is not ep

    def _retarget_progress(self, job: PhysicsJob, sides: list[str], n: int, stage: str, done: int) -> None:
        """The retargeting's stages (every hand's "solve <side> hand", ``n`` frames each, then each hand's
        "tactile + metrics <side> hand", counted as a quarter of its frames) as one count, so that the bar never
        moves back."""
        k = next((i for i, s in enumerate(sides) if f" {s} hand" in stage), 0)
        metrics = max(n // 4, 1)
        solving = stage.startswith("solve")
        units = k * n + min(int(done), n) if solving else len(sides) * n + (k + min(int(done), 1)) * metrics
        self._progress(job, "retarget", units, len(sides) * (n + metrics))

    def _progress(self, job: PhysicsJob, stage: str, done: int, total: int) -> None:
        job.stage, job.progress = stage, (int(done), int(total))
        self._emit("physics_progress", job)

    def _physics_session(self, ep: LoadedEpisode) -> RetargetSession:
        """The check's own retargeting session of ``ep`` (own kinematics, the studio's cache), made once."""
        with self._lock:
            held = self._physics_session_of
            if held is not None and held[0] is ep:
                return held[1]
        session = RetargetSession(ep.episode, hand_urdf=self.hand_urdf, glove_urdf=self.glove_urdf,
                                  cache=ep.session.cache)  # fmt: skip
        with self._lock:
            self._physics_session_of = (ep, session)
        return session

    def table_pose_of(self, ep: LoadedEpisode) -> np.ndarray:
        """``T_world_table`` of ``ep`` (estimated once, as :meth:`table_pose` does for the open episode)."""
        if ep.table is None:
            ep.table = estimate_table_pose(ep.episode)
        return ep.table

    def _forget_physics(self) -> None:
        """A new episode is open: the check shown and the session of the old one go (a running check stops)."""
        self.cancel_physics_check()
        self.physics_run = None
        self._physics_session_of = None
        self._physics_params_of = {}  # a preset file edited since is read again
