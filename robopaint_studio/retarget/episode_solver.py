"""The episode solve: every frame of one hand in order, each warm-started from (and smoothed to) the previous
one, with progress and cancellation (no caching: :class:`~robopaint_studio.retarget.jobs.SolutionCache` and
the session's threads are the jobs' business).

    sol = solve_episode(inputs, params, progress=..., cancel=...)   # cheap to redo for new params
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from robopaint_studio.models.dexh13 import NQ
from robopaint_studio.retarget.frame_solver import FrameSolution, FrameSolver
from robopaint_studio.retarget.kernels import TERM_NAMES
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.problem import EpisodeInputs, pair_weights

__all__ = ["CancelFlag", "EpisodeSolution", "ProgressFn", "is_cancelled", "solve_episode"]

#: ``progress(done, total)``
ProgressFn = Callable[[int, int], object]
#: an Event, or a callable that says whether to stop
CancelFlag = threading.Event | Callable[[], bool]


@dataclass
class EpisodeSolution:
    """A solved episode (or its first ``n_solved`` frames when ``cancelled``): ``q`` (n, 16),
    ``T_world_wrist`` (n, 4, 4), ``losses`` {term: (n,)}, ``iterations`` (n,), ``converged`` (n,) bool."""

    key: str
    params_hash: str
    q: np.ndarray
    T_world_wrist: np.ndarray
    losses: dict[str, np.ndarray]
    iterations: np.ndarray
    converged: np.ndarray
    n_solved: int
    cancelled: bool = False
    T_measured: np.ndarray | None = field(default=None, repr=False)
    seconds: float = 0.0

    def frame(self, i: int) -> FrameSolution:
        return FrameSolution(
            self.q[i].copy(),
            self.T_world_wrist[i].copy(),
            {k: float(v[i]) for k, v in self.losses.items()},
            int(self.iterations[i]),
            bool(self.converged[i]),
            None if self.T_measured is None else self.T_measured[i],
            self.q[i] - self.q[i - 1] if i > 0 else None,
        )


def is_cancelled(cancel: CancelFlag | None) -> bool:
    """Whether ``cancel`` (None, an Event or a callable) says stop."""
    if cancel is None:
        return False
    if isinstance(cancel, threading.Event):
        return cancel.is_set()
    return bool(cancel())


def solve_episode(
    inputs: EpisodeInputs,
    params: RetargetParams,
    *,
    progress: ProgressFn | None = None,
    cancel: CancelFlag | None = None,
    progress_every: int = 10,
    solver: FrameSolver | None = None,
) -> EpisodeSolution:
    """Retarget every frame in order, each warm-started from (and smoothed to) the previous one.

    ``progress(i, n)`` is called every ``progress_every`` frames and at the end (i = frames done);
    ``cancel`` (an Event or a callable) is polled every frame: when set, the frames solved so far are
    returned with ``cancelled=True``. ``solver``: a :class:`FrameSolver` of ``inputs.problem`` to reuse (None:
    one built for this solve).
    """
    if solver is None:
        solver = FrameSolver(inputs.problem)
    elif solver.problem is not inputs.problem:
        raise ValueError("solve_episode: the solver was built for another problem")
    n = len(inputs)
    t0 = time.perf_counter()
    Qs = np.zeros((n, NQ))
    Ts = np.tile(np.eye(4), (n, 1, 1))
    losses = {k: np.full(n, np.nan) for k in [*TERM_NAMES, "total"]}
    iters = np.zeros(n, dtype=np.int64)
    conv = np.zeros(n, dtype=bool)
    W = None
    if params.tactile_weight > 0 and len(inputs.problem.glove_flat):
        W = pair_weights(inputs.pair_force, inputs.problem, params)
    solve = solver.solve
    prev: FrameSolution | None = None
    done = 0
    cancelled = False
    for i in range(n):
        if is_cancelled(cancel):
            cancelled = True
            break
        sol = solve(inputs.frame(i, None if W is None else W[i]), params, warm_start=prev)
        Qs[i] = sol.q
        Ts[i] = sol.T_world_wrist
        for k, v in sol.losses.items():
            losses[k][i] = v
        iters[i] = sol.iterations
        conv[i] = sol.converged
        prev = sol
        done = i + 1
        if progress is not None and (done % progress_every == 0):
            progress(done, n)
    if progress is not None and done % progress_every != 0:
        progress(done, n)
    return EpisodeSolution(
        inputs.key,
        params.hash(),
        Qs,
        Ts,
        losses,
        iters,
        conv,
        done,
        cancelled,
        inputs.T_world_wrist.copy(),
        time.perf_counter() - t0,
    )
