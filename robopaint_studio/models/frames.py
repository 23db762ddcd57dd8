"""Fixed frames shared by the hand models (glove and robot hand)."""

from __future__ import annotations

import numpy as np

__all__ = ["T_WRIST_BASE"]

#: ``T_wrist_base`` (4x4): the vendor's ``base_tf_rel_wrist`` (rotation rows [[0, 0, 1], [0, -1, 0], [1, 0, 0]],
#: zero translation), read as the pose of the hand-model ``base_link`` in the wrist frame.
#:
#: The stored DF-2 handpose is ``T_world_wrist``; the glove (and robot-hand) base_link is then at
#: ``T_world_base = T_world_wrist @ T_WRIST_BASE``. The direction is our reading of the vendor's name and not
#: verified against data; the matrix is its own inverse (a symmetric rotation: a half-turn about (1, 0, 1)/sqrt 2),
#: so the two readings agree here anyway.
T_WRIST_BASE: np.ndarray = np.array(
    [
        [0.0, 0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
)
T_WRIST_BASE.setflags(write=False)
