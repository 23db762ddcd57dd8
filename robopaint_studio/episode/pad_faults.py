"""Tactile pads that do not work, found in blocks of rows: **stuck** (every value of the pad repeats exactly, not
all zero, for :data:`STUCK_RUN_S` or more: a live sensor's noise never repeats that long, while a pad without
contact may read exact zeros) and **saturated** (a taxel holds its highest reading of the episode for
:data:`SATURATED_RUN_S` or more: a reading clipped at the sensor's full scale; a live reading below it keeps
moving). A pad that never changes at all is found by ``inspect`` itself (dead or disconnected).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .tactile import HEADER_WIDTH, PadLayout, TactileLayout

__all__ = ["BLOCK", "SATURATED_RUN_S", "STUCK_RUN_S", "mark_repeats", "saturated_frames", "stuck_frames"]

BLOCK = 256
#: a pad repeating all its values (not all zero) this long (s) is stuck over those frames
STUCK_RUN_S = 1.0
#: a taxel value at the episode's highest reading this long (s) is saturated over those frames
SATURATED_RUN_S = 0.2


def mark_repeats(rows: np.ndarray, previous: np.ndarray | None, layout: TactileLayout, repeats: np.ndarray,
                  start: int) -> None:  # fmt: skip
    """Set ``repeats[p, start + i]`` where pad ``p``'s values in ``rows[i]`` are exactly those of the frame before
    (``previous``: the row before ``rows``, None at the start) and not all zero."""
    before = rows[:-1] if previous is None else np.vstack([previous[None], rows[:-1]])
    first = 1 if previous is None else 0
    for p, pad in enumerate(layout.pads):
        cols = slice(pad.offset, pad.offset + pad.width)
        same = (rows[first:, cols] == before[:, cols]).all(axis=1) & (rows[first:, cols] != 0).any(axis=1)
        repeats[p, start + first : start + len(rows)] = same


def stuck_frames(repeats: np.ndarray, min_frames: int) -> np.ndarray:
    """Frames of runs of at least ``min_frames`` (>= 2) frames with identical values: a run of k repeats is k + 1
    frames (the first, and the k that repeat it)."""
    min_frames = max(2, min_frames)
    frames: list[np.ndarray] = []
    padded = np.r_[False, repeats, False].astype(np.int8)
    starts = np.flatnonzero(np.diff(padded) == 1)  # first repeating frame of each run
    ends = np.flatnonzero(np.diff(padded) == -1)  # one past its last
    for a, b in zip(starts, ends, strict=True):
        if b - a + 1 >= min_frames:
            frames.append(np.arange(a - 1, b))
    return np.concatenate(frames) if frames else np.zeros(0, np.int64)




def _runs_at_least(mask: np.ndarray, min_frames: int) -> np.ndarray:
    """(n,) bool: the frames of ``mask``'s runs of True (along axis 0 of an (n, k) mask, any column) that last at
    least ``min_frames``."""
    out = np.zeros(mask.shape[0], bool)
    padded = np.vstack([np.zeros((1, mask.shape[1]), bool), mask, np.zeros((1, mask.shape[1]), bool)])
    step = np.diff(padded.astype(np.int8), axis=0)
    for col in np.flatnonzero(mask.any(axis=0)):
        starts, ends = np.flatnonzero(step[:, col] == 1), np.flatnonzero(step[:, col] == -1)
        for a, b in zip(starts, ends, strict=True):
            if b - a >= min_frames:
                out[a:b] = True
    return out


def saturated_frames(read_rows: Callable[[slice], np.ndarray], n: int, layout: TactileLayout, hi: np.ndarray,
                     lo: np.ndarray, fps: float, stuck: np.ndarray) -> dict[PadLayout, np.ndarray]:  # fmt: skip
    """Per pad, the frames where one of its taxel values holds its highest reading ``hi`` (per column, from a
    first pass; ``lo`` the lowest) for :data:`SATURATED_RUN_S` or more; ``read_rows(slice)`` gives the rows
    again, block by block. Columns that never change, the pads' headers and the frames where a whole pad is
    stuck (``stuck`` (pads, n), see :func:`mark_repeats`) are left out."""
    min_frames = max(2, round(SATURATED_RUN_S * fps))
    live = np.isfinite(hi) & (hi > 0) & (hi > lo)
    for pad in layout.pads:
        if pad.taxels is not None:
            live[pad.offset : pad.offset + HEADER_WIDTH] = False  # header counts and totals: not readings
    if not live.any() or n < min_frames:
        return {}
    cols = np.flatnonzero(live)
    at_max = np.zeros((n, len(cols)), bool)  # only the live columns: n x (taxel values), bools
    for start in range(0, n, BLOCK):
        rows = read_rows(slice(start, min(n, start + BLOCK)))
        at_max[start : start + len(rows)] = rows[:, cols] == hi[cols]
    out = {}
    for p, pad in enumerate(layout.pads):
        mine = (cols >= pad.offset) & (cols < pad.offset + pad.width)
        if not mine.any():
            continue
        frames = _runs_at_least(at_max[:, mine], min_frames) & ~stuck[p]
        if frames.any():
            out[pad] = np.flatnonzero(frames)
    return out
