"""State / action layout of the exported LeRobot frames.

Per hand (22 values), in this order::

    [wrist position x, y, z (m), wrist rotation vector x, y, z (rad), DexH13 joints 0..15 (rad)]

* Frames: the wrist pose is expressed in the **robot base frame**, ``T_robotbase_wrist = T_robotbase_world @
  T_world_wrist`` (``T_a_b`` maps points in frame b to frame a; 4x4 homogeneous, metres). Without a robot scene
  ``T_world_robotbase`` is the identity and the pose stays in the DF-2 world frame.
* Rotation convention at this boundary: ``rotvec = axis * angle`` (rad) of the active rotation
  ``R_robotbase_wrist`` (the 3x3 block of ``T_robotbase_wrist``; columns are the wrist axes in the base frame),
  as ``scipy.spatial.transform.Rotation.from_matrix(R).as_rotvec()``; angle in [0, pi]. Beware the wrap near pi
  (the vector flips), as with any rotation-vector action.
* Joints: :func:`~robopaint_studio.models.dexh13.DEXH13_JOINT_NAMES` order (index, middle, ring, thumb; 0..3).

Bimanual layout: **right hand first, then left** (only the hands present). ``observation.state`` =
``[hands..., arm joints (rad)...]`` (arm joints only when a robot scene with an arm is set): 22 (one hand),
44 (two hands), plus ``n_arm``. ``action`` = the paper's ``a = [pos(3), rot(3), j_dex(16)]`` per hand, i.e. the
hand part of the **next** frame's state (the last frame repeats itself): 22 or 44, no arm joints.
pi0 / pi0.5 pad state and action to 32 dims, so only the one-hand layout (22, or 22 + a 6/7-joint arm = 28/29)
fits without truncation; two hands (44) need a model with a wider action space.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from robopaint_studio.geometry import invert_transform
from robopaint_studio.models.dexh13 import DEXH13_JOINT_NAMES

__all__ = ["HAND_DIM", "SIDE_ORDER", "HandArrays", "hand_names", "hand_state", "state_action", "state_names"]

HAND_DIM = 22
SIDE_ORDER = ("right", "left")
ROTATION_INFO = "rotation: axis-angle rotation vector (rad) of R_robotbase_wrist, in the robot base frame"


@dataclass(frozen=True)
class HandArrays:
    """One hand's retargeted track: ``T_world_wrist`` (n, 4, 4) wrist -> DF-2 world (m), ``q`` (n, 16) DexH13
    joint angles (rad, :func:`DEXH13_JOINT_NAMES` order)."""

    T_world_wrist: np.ndarray
    q: np.ndarray

    @property
    def n_frames(self) -> int:
        return len(self.q)


def hand_names(side: str) -> list[str]:
    """The 22 names of one hand's block: ``{side}_wrist_{x,y,z}``, ``{side}_wrist_rotvec_{x,y,z}``, joints."""
    return (
        [f"{side}_wrist_{a}" for a in "xyz"]
        + [f"{side}_wrist_rotvec_{a}" for a in "xyz"]
        + list(DEXH13_JOINT_NAMES(side))
    )


def hand_state(hand: HandArrays, T_world_robotbase: np.ndarray | None = None) -> np.ndarray:
    """(n, 22) float64 ``[pos (m), rotvec (rad), q (rad)]`` with the wrist pose in the robot base frame."""
    T = np.asarray(hand.T_world_wrist, dtype=np.float64)
    q = np.asarray(hand.q, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or q.shape != (len(T), 16):
        raise ValueError(f"expected T_world_wrist (n, 4, 4) and q (n, 16), got {T.shape} and {q.shape}")
    if T_world_robotbase is not None:
        T = invert_transform(np.asarray(T_world_robotbase, dtype=np.float64)) @ T
    rotvec = Rotation.from_matrix(T[:, :3, :3]).as_rotvec()
    return np.concatenate([T[:, :3, 3], rotvec, q], axis=1)


def _sides(hands: dict[str, HandArrays]) -> list[str]:
    bad = set(hands) - set(SIDE_ORDER)
    if bad or not hands:
        raise ValueError(f"expected hands keyed 'right' and/or 'left', got {sorted(hands)}")
    return [s for s in SIDE_ORDER if s in hands]


def state_names(
    sides: Sequence[str], arm_joint_names: tuple[str, ...] = ()
) -> tuple[list[str], list[str]]:
    """(state names, action names) for hands ``sides`` (right first) and optional arm joints."""
    hands = [n for s in SIDE_ORDER if s in sides for n in hand_names(s)]
    return hands + [f"arm_{n}" for n in arm_joint_names], list(hands)


def state_action(
    hands: dict[str, HandArrays],
    T_world_robotbase: np.ndarray | None = None,
    arm_q: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(state (n, 22 * hands + n_arm), action (n, 22 * hands)) float32; action[i] = hand state[min(i + 1, n - 1)]."""
    blocks = [hand_state(hands[s], T_world_robotbase) for s in _sides(hands)]
    n = len(blocks[0])
    if any(len(b) != n for b in blocks):
        raise ValueError("all hands must have the same number of frames")
    hand_part = np.concatenate(blocks, axis=1)
    state = hand_part
    if arm_q is not None:
        arm = np.asarray(arm_q, dtype=np.float64)
        if arm.ndim != 2 or len(arm) != n:
            raise ValueError(f"expected arm_q (n={n}, n_arm), got {arm.shape}")
        state = np.concatenate([hand_part, arm], axis=1)
    nxt = np.minimum(np.arange(n) + 1, n - 1)
    return state.astype(np.float32), hand_part[nxt].astype(np.float32)
