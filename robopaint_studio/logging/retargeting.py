"""The retargeting in Rerun: the DexH13 solution of an episode (solved here or given) and its series: losses
per term, iterations and per-frame metrics."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Literal

import numpy as np
import rerun as rr

from ._columns import send_series, series_names

if TYPE_CHECKING:
    from ..episode.reader import Episode
    from ..models.kinematic_model import KinematicModel
    from ..retarget import EpisodeSolution

__all__ = ["SolutionArg", "log_solution_series", "resolve_solutions"]

#: ``"solve"`` (solve with the default parameters), ``{side: EpisodeSolution}`` or None (no DexH13).
SolutionArg = Literal["solve"] | Mapping[str, "EpisodeSolution"] | None


def resolve_solutions(ep: Episode, solution: SolutionArg) -> dict[str, EpisodeSolution]:
    """The DexH13 solution of every hand ``solution`` asks for (see :data:`SolutionArg`), by side."""
    if solution is None:
        return {}
    if isinstance(solution, str):
        if solution != "solve":
            raise ValueError(f"solution must be None, 'solve' or {{side: EpisodeSolution}}, not {solution!r}")
        from ..retarget.jobs import RetargetSession
        from ..retarget.params import RetargetParams

        return dict(RetargetSession(ep).solve_episode(RetargetParams()))
    return dict(solution)


def log_solution_series(
    rec: rr.RecordingStream, side: str, sol: EpisodeSolution, dex: KinematicModel | None, obs_ts: np.ndarray
) -> None:
    """Losses per term, iterations and per-frame metrics of one hand's :class:`EpisodeSolution` (its first
    ``n_solved`` frames)."""
    m = int(sol.n_solved)
    if m == 0:
        return
    fr = np.arange(m)
    ts = obs_ts[:m]
    losses = sol.losses
    if losses:
        names = sorted(losses)
        series_names(rec, f"series/retarget/{side}/losses", names)
        send_series(rec, f"series/retarget/{side}/losses", fr, ts,
                    np.stack([np.asarray(losses[k][:m], np.float64) for k in names], axis=1))  # fmt: skip
    series_names(rec, f"series/retarget/{side}/iterations", ["iterations"])
    send_series(rec, f"series/retarget/{side}/iterations", fr, ts, np.asarray(sol.iterations[:m], np.float64))
    metrics: dict[str, np.ndarray] = {}
    if dex is not None:
        from ..retarget.metrics import coupling_violation, joints_at_limits

        q = np.asarray(sol.q[:m], np.float64)
        metrics["joints_at_limits"] = np.asarray(joints_at_limits(q, dex.lower, dex.upper), np.float64).reshape(m)
        metrics["coupling_violation_rad"] = np.asarray(coupling_violation(q), np.float64).reshape(m)
    metrics["converged"] = np.asarray(sol.converged[:m], np.float64)
    if metrics:
        names = list(metrics)
        series_names(rec, f"series/retarget/{side}/metrics", names)
        send_series(rec, f"series/retarget/{side}/metrics", fr, ts, np.stack([metrics[k] for k in names], axis=1))
