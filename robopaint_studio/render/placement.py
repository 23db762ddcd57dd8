"""Where things are when the recording does not say: the table top, and a robot base that can reach the
demonstration. Heuristics over the episode, each overridable by the caller (and in the GUI)."""

from __future__ import annotations

import numpy as np

from ..episode.reader import Episode
from ..geometry import make_transform

__all__ = ["default_T_world_robotbase", "episode_robot_base"]


def default_T_world_robotbase(
    T_world_table: np.ndarray, wrist_positions: np.ndarray, *, setback_m: float = 0.6
) -> np.ndarray:
    """``T_world_robotbase`` (4, 4): the base on the table top, z up (the table normal), ``setback_m`` metres
    behind the wrists' mean position along the table's -x axis, x pointing at them: a UR5-sized arm (0.85 m
    reach) then reaches the workspace. ``wrist_positions`` (n, 3) world metres (NaN rows ignored)."""
    w = np.asarray(wrist_positions, dtype=np.float64).reshape(-1, 3)
    w = w[np.isfinite(w).all(axis=1)]
    R_table, origin = T_world_table[:3, :3], T_world_table[:3, 3]
    z, x = R_table[:, 2], R_table[:, 0]
    centre = w.mean(axis=0) if len(w) else origin
    on_table = centre - np.dot(centre - origin, z) * z
    base = on_table - setback_m * x
    return make_transform(R_table, base)


def episode_robot_base(episode: Episode, side: str, T_world_table: np.ndarray) -> np.ndarray:
    """The default ``T_world_robotbase`` of an episode: behind the measured (glove) wrists of hand ``side``,
    which do not depend on the retargeting parameters, so the robot stays put while they are tuned."""
    wrists = episode.hands[side].handpose()[:, :3]
    return default_T_world_robotbase(T_world_table, wrists)
