"""The retargeting API a GUI drives live: one session per open episode.

    session = RetargetSession(episode)                      # models + glove precompute, once (both hands)
    frame   = session.solve_current(i, params)              # {side: FrameSolution}, fast enough for a slider
    handle  = session.start_episode_solve(params, on_progress, on_done)   # background thread
    handle.cancel(); handle.wait()

Threads. :meth:`RetargetSession.solve_current` and :meth:`RetargetSession.solve_episode` run in the caller's
thread on the session's "live" kinematics; background solves run on a second copy of the kinematics (the
pinocchio ``Data`` buffers are per copy), so a slider can keep solving single frames while an episode solve
runs. One background solve at a time: starting a new one cancels the previous one (the solver polls the
cancel flag every frame, so it stops within about a millisecond) and the new one begins once the old thread
has returned. ``on_progress(done, total)`` and ``on_done(handle)`` are called in the worker thread: a GUI
hands them to its own loop.

Caching. Complete episode solutions are kept in the session's :class:`SolutionCache`
keyed by (episode + hand + models, ``params.hash()``): a solve with parameters seen before returns at once,
and :meth:`solve_current` returns the cached frame when the episode was solved with exactly these parameters.
Otherwise it warm-starts from the neighbouring frame (t - 1) of the most recent complete episode solution
(any parameters) or of the last live solution, as the episode solver itself warm-starts from t - 1; frame 0,
or no neighbour at all, is a cold start.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from robopaint_studio.models.kinematic_model import urdfs_by_side
from robopaint_studio.retarget.episode_solver import CancelFlag, EpisodeSolution, ProgressFn, solve_episode
from robopaint_studio.retarget.frame_solver import FrameSolution, FrameSolver
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.problem import EpisodeInputs, RetargetProblem

if TYPE_CHECKING:
    from robopaint_studio.episode import Episode

__all__ = ["SIDES", "RetargetSession", "SolutionCache", "SolveHandle", "UrdfPaths", "usable_sides"]

SIDES: tuple[str, ...] = ("right", "left")


class SolutionCache:
    """A tiny in-memory LRU of :class:`EpisodeSolution` by (episode key, params hash); thread-safe."""

    def __init__(self, maxsize: int = 8) -> None:
        self.maxsize = int(maxsize)
        self._d: OrderedDict[tuple[str, str], EpisodeSolution] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def get(self, key: str, params_hash: str) -> EpisodeSolution | None:
        with self._lock:
            sol = self._d.get((key, params_hash))
            if sol is None:
                self.misses += 1
                return None
            self._d.move_to_end((key, params_hash))
            self.hits += 1
            return sol

    def put(self, sol: EpisodeSolution) -> None:
        with self._lock:
            self._d[(sol.key, sol.params_hash)] = sol
            self._d.move_to_end((sol.key, sol.params_hash))
            while len(self._d) > self.maxsize:
                self._d.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._d.clear()

    def __len__(self) -> int:
        return len(self._d)

    def solve_episode(
        self,
        inputs: EpisodeInputs,
        params: RetargetParams,
        *,
        progress: ProgressFn | None = None,
        cancel: CancelFlag | None = None,
        progress_every: int = 10,
        solver: FrameSolver | None = None,
    ) -> EpisodeSolution:
        """:func:`~robopaint_studio.retarget.episode_solver.solve_episode` through this cache: a solution of
        (``inputs.key``, ``params.hash()``) seen before is returned as is (``progress`` told it is done);
        otherwise solved and, when complete (not cancelled), kept."""
        hit = self.get(inputs.key, params.hash())
        if hit is not None:
            if progress is not None:
                progress(hit.n_solved, len(inputs))
            return hit
        sol = solve_episode(
            inputs, params, progress=progress, cancel=cancel, progress_every=progress_every, solver=solver
        )
        if not sol.cancelled:
            self.put(sol)
        return sol


def usable_sides(episode: Episode) -> list[str]:
    """The hands of ``episode`` that have joints and wrist poses (right first)."""
    out = []
    for side in SIDES:
        hand = episode.hands.get(side)
        if hand is not None and hand.paths.joints is not None and hand.paths.handpose is not None:
            out.append(side)
    return out


@dataclass
class SolveHandle:
    """A background episode solve. ``result``: ``{side: EpisodeSolution}`` once finished (partial and
    ``cancelled`` when cancelled); ``error``: the exception that stopped it, if any."""

    params: RetargetParams
    params_hash: str
    result: dict[str, EpisodeSolution] = field(default_factory=dict)
    error: BaseException | None = None
    started: float = field(default_factory=time.perf_counter)
    seconds: float = 0.0
    n_sides: int = 0
    _event: threading.Event = field(default_factory=threading.Event, repr=False)
    _finished: threading.Event = field(default_factory=threading.Event, repr=False)
    _thread: threading.Thread | None = field(default=None, repr=False)

    def cancel(self) -> None:
        """Ask the worker to stop (returns at once; :meth:`wait` for it)."""
        self._event.set()

    @property
    def cancel_requested(self) -> bool:
        return self._event.is_set()

    @property
    def done(self) -> bool:
        return self._finished.is_set()

    @property
    def cancelled(self) -> bool:
        """Finished without an error but without every frame of every hand (it was cancelled)."""
        if not self.done or self.error is not None:
            return False
        return len(self.result) < self.n_sides or any(s.cancelled for s in self.result.values())

    def wait(self, timeout: float | None = None) -> bool:
        """Block until finished (or ``timeout`` seconds); True when finished."""
        return self._finished.wait(timeout)


UrdfPaths = str | Path | Sequence[str | Path] | Mapping[str, str | Path] | None


def _describe(urdfs: dict[str, Path], sides: list[str]) -> str | None:
    """One provenance string for the URDFs in use (``None``: the project's own for every hand)."""
    used = {s: str(urdfs[s]) for s in sides if s in urdfs}
    if not used:
        return None
    return ", ".join(f"{s}={p}" for s, p in used.items())


class RetargetSession:
    """Per-episode retargeting state: one :class:`RetargetProblem` and its :class:`EpisodeInputs` per hand.

    ``episode``: an open :class:`~robopaint_studio.episode.Episode` (kept open by the caller while the session
    is used). ``sides``: the hands to retarget (default: every hand with joints and wrist poses).
    ``hand_urdf`` / ``glove_urdf``: other DexH13 / glove URDFs (default: the project's): one path, several,
    or ``{side: path}``; each URDF serves the hand it describes (see ``urdfs_by_side`` in
    :mod:`~robopaint_studio.models.kinematic_model`), the other hand keeps the project's model. ``cache``: where
    complete solutions go (default: a cache of this session's own).
    """

    def __init__(
        self,
        episode: Episode,
        *,
        sides: Iterable[str] | None = None,
        hand_urdf: UrdfPaths = None,
        glove_urdf: UrdfPaths = None,
        cache: SolutionCache | None = None,
        key: str | None = None,
    ) -> None:
        t0 = time.perf_counter()
        self.episode = episode
        self.sides = list(sides) if sides is not None else usable_sides(episode)
        if not self.sides:
            raise ValueError(f"{getattr(episode, 'path', 'episode')}: no hand with joints and wrist poses")
        hands, gloves = urdfs_by_side(hand_urdf), urdfs_by_side(glove_urdf)
        #: The URDF each hand uses ("bundled" for the project's own), as recorded in DF-2R provenance.
        self.hand_urdfs = {s: str(hands[s]) if s in hands else "bundled" for s in self.sides}
        self.glove_urdfs = {s: str(gloves[s]) if s in gloves else "bundled" for s in self.sides}
        self.hand_urdf = _describe(hands, self.sides)
        self.glove_urdf = _describe(gloves, self.sides)
        path = getattr(episode, "path", None)
        base = key if key is not None else (str(Path(path).resolve()) if path is not None else f"episode-{id(episode)}")
        self.key = f"{base}|hand={self.hand_urdf or 'bundled'}|glove={self.glove_urdf or 'bundled'}"
        self.cache = cache if cache is not None else SolutionCache(maxsize=16)
        self.problems: dict[str, RetargetProblem] = {}
        self.inputs: dict[str, EpisodeInputs] = {}
        for side in self.sides:
            problem = RetargetProblem.load(side, hand_urdf=hands.get(side), glove_urdf=gloves.get(side))
            self.problems[side] = problem
            self.inputs[side] = EpisodeInputs.from_episode(episode, problem, key=f"{self.key}:{side}")
        # A second set of kinematics (own pinocchio Data) for the background worker; arrays are shared.
        self._worker_inputs = {
            side: dataclasses.replace(inp, problem=inp.problem.copy()) for side, inp in self.inputs.items()
        }
        # The per-frame solvers of each set (their row sets and plans persist between solves)
        self._live_solvers = {side: FrameSolver(inp.problem) for side, inp in self.inputs.items()}
        self._worker_solvers = {side: FrameSolver(inp.problem) for side, inp in self._worker_inputs.items()}
        self._live_lock = threading.Lock()
        self._job_lock = threading.Lock()
        self._job: SolveHandle | None = None
        self._latest: dict[str, EpisodeSolution] = {}
        self._live: dict[str, tuple[int, FrameSolution]] = {}
        self.precompute_seconds = time.perf_counter() - t0

    # ------------------------------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return len(next(iter(self.inputs.values())))

    def cached(self, params: RetargetParams) -> dict[str, EpisodeSolution] | None:
        """``{side: EpisodeSolution}`` when every hand was solved completely with ``params``, else None."""
        ph = params.hash()
        out = {}
        for side, inp in self.inputs.items():
            sol = self.cache.get(inp.key, ph)
            if sol is None or sol.cancelled:
                return None
            out[side] = sol
        return out

    def _neighbour(self, side: str, frame: int) -> FrameSolution | None:
        if frame <= 0:
            return None
        latest = self._latest.get(side)
        if latest is not None and frame - 1 < latest.n_solved:
            return latest.frame(frame - 1)
        live = self._live.get(side)
        if live is not None and live[0] == frame - 1:
            return live[1]
        return None

    def solve_current(
        self, frame: int, params: RetargetParams, *, sides: Iterable[str] | None = None
    ) -> dict[str, FrameSolution]:
        """Solve frame ``frame`` of each hand with ``params`` (see the module doc for warm starts)."""
        n = self.n_frames
        if not -n <= frame < n:
            raise IndexError(f"frame {frame} out of range for {n} frames")
        frame %= n
        ph = params.hash()
        out: dict[str, FrameSolution] = {}
        with self._live_lock:
            for side in self.sides if sides is None else list(sides):
                inp = self.inputs[side]
                sol = self.cache.get(inp.key, ph)
                if sol is not None and frame < sol.n_solved:
                    out[side] = sol.frame(frame)
                    continue
                fs = self._live_solvers[side].solve(inp.frame(frame), params, warm_start=self._neighbour(side, frame))
                self._live[side] = (frame, fs)
                out[side] = fs
        return out

    def _remember(self, side: str, sol: EpisodeSolution) -> None:
        if not sol.cancelled:
            self._latest[side] = sol

    def solve_episode(
        self,
        params: RetargetParams,
        *,
        progress: ProgressFn | None = None,
        cancel: threading.Event | Callable[[], bool] | None = None,
        progress_per_side: Callable[[str, int, int], object] | None = None,
    ) -> dict[str, EpisodeSolution]:
        """Solve every frame of every hand in the caller's thread (cached). ``progress(done, total)`` counts
        frames over all hands; ``progress_per_side(side, done, n)`` per hand. A cancelled solve returns what
        it has, marked ``cancelled``, and stops before the next hand."""
        with self._live_lock:
            return self._solve_all(self.inputs, self._live_solvers, params, progress, cancel, progress_per_side)

    def _solve_all(
        self,
        inputs: dict[str, EpisodeInputs],
        solvers: dict[str, FrameSolver],
        params: RetargetParams,
        progress: ProgressFn | None,
        cancel: CancelFlag | None,
        progress_per_side: Callable[[str, int, int], object] | None,
    ) -> dict[str, EpisodeSolution]:
        total = sum(len(inp) for inp in inputs.values())
        out: dict[str, EpisodeSolution] = {}
        offset = 0
        for side, inp in inputs.items():

            def cb(i: int, n: int, _side: str = side, _offset: int = offset) -> None:
                if progress is not None:
                    progress(_offset + i, total)
                if progress_per_side is not None:
                    progress_per_side(_side, i, n)

            sol = self.cache.solve_episode(inp, params, progress=cb, cancel=cancel, solver=solvers[side])
            out[side] = sol
            self._remember(side, sol)
            offset += len(inp)
            if sol.cancelled:
                break
        return out

    # ------------------------------------------------------------------------------------------------
    def start_episode_solve(
        self,
        params: RetargetParams,
        on_progress: ProgressFn | None = None,
        on_done: Callable[[SolveHandle], object] | None = None,
    ) -> SolveHandle:
        """Solve the whole episode (every hand) in a background thread; cancels a solve still running."""
        handle = SolveHandle(params, params.hash(), n_sides=len(self.inputs))
        with self._job_lock:
            previous = self._job
            if previous is not None:
                previous.cancel()
            self._job = handle
            thread = threading.Thread(
                target=self._run, args=(handle, previous, on_progress, on_done), name="retarget-episode", daemon=True
            )
            handle._thread = thread
            thread.start()
        return handle

    @property
    def current_job(self) -> SolveHandle | None:
        return self._job

    def cancel(self) -> None:
        """Cancel the running background solve, if any."""
        job = self._job
        if job is not None:
            job.cancel()

    def _run(
        self,
        handle: SolveHandle,
        previous: SolveHandle | None,
        on_progress: ProgressFn | None,
        on_done: Callable[[SolveHandle], object] | None,
    ) -> None:
        try:
            if previous is not None and previous._thread is not None:
                previous._thread.join()
            if not handle.cancel_requested:
                handle.result = self._solve_all(
                    self._worker_inputs, self._worker_solvers, handle.params, on_progress, handle._event, None
                )
        except BaseException as exc:  # noqa: BLE001 - reported on the handle, never lost in the thread
            handle.error = exc
        finally:
            handle.seconds = time.perf_counter() - handle.started
            handle._finished.set()
            if on_done is not None:
                try:
                    on_done(handle)
                except Exception as exc:  # noqa: BLE001
                    if handle.error is None:
                        handle.error = exc
