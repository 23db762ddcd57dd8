"""What the LeRobot writer takes: one retargeted, robot-replayed episode as plain arrays."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from ..features import HandArrays

__all__ = ["EpisodeData"]


@dataclass
class EpisodeData:
    """One retargeted, robot-replayed episode as plain arrays (n frames at ``fps``).

    ``hands``: {"right"/"left": :class:`HandArrays`} (T_world_wrist (n, 4, 4) m, q (n, 16) rad).
    ``T_world_robotbase`` (4, 4): robot base -> DF-2 world (None: poses stay in the world frame).
    ``arm_q`` (n, n_arm) rad with ``arm_joint_names``. ``images``: {view: iterable of n (H, W, 3) uint8 RGB
    frames}, consumed once, streamed into the encoder. ``tactile`` (n, n_pads) per-pad totals with
    ``tactile_names``.
    """

    task: str
    fps: float
    hands: dict[str, HandArrays]
    images: dict[str, Iterable[np.ndarray]] = field(default_factory=dict)
    T_world_robotbase: np.ndarray | None = None
    arm_q: np.ndarray | None = None
    arm_joint_names: tuple[str, ...] = ()
    tactile: np.ndarray | None = None
    tactile_names: tuple[str, ...] = ()
    tactile_unit: str = "per-pad total of the synthesised DexH13 taxel signals"

    @property
    def n_frames(self) -> int:
        return next(iter(self.hands.values())).n_frames
