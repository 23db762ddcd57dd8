"""Tactile pads that do not work, found in blocks of rows: **stuck** (every value of the pad repeats exactly, not
all zero, for :data:`STUCK_RUN_S` or more: a live sensor's noise never repeats that long, while a pad without
contact may read exact zeros) and **saturated** (a taxel holds its highest reading of the episode for
:data:`SATURATED_RUN_S` or more: a reading clipped at the sensor's full scale; a live reading below it keeps
moving). A pad that never changes at all is found by ``inspect`` itself (dead or disconnected).
"""

from __future__ import annotations

import numpy as np

from .tactile import HEADER_WIDTH, PadLayout, TactileLayout

__all__ = ["BLOCK", "SATURATED_RUN_S", "STUCK_RUN_S", "SaturationScan", "mark_repeats", "stuck_frames"]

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




class SaturationScan:
    """Finds saturated taxel values in one pass over the rows, block by block (:meth:`add`), without knowing the
    episode's highest readings in advance: per column it follows the highest value so far and the run of frames
    holding it; a run at a value later exceeded is forgotten (:meth:`frames` keeps the runs at the final one)."""

    def __init__(self, width: int, fps: float) -> None:
        self.min_frames = max(2, round(SATURATED_RUN_S * fps))
        self.top = np.full(width, -np.inf, np.float32)
        self.start = np.full(width, -1, np.int64)  # first frame of the run at ``top`` going on, -1: none
        self.runs: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []  # columns, first, last, value
        self.n = 0

    def _close(self, columns: np.ndarray, end: int) -> None:
        long = columns[end - self.start[columns] >= self.min_frames]
        if long.size:
            self.runs.append((long, self.start[long].copy(), np.full(long.size, end - 1), self.top[long].copy()))

    def add(self, rows: np.ndarray) -> None:
        """The next rows (k, width) of the stream."""
        for row in np.asarray(rows, dtype=np.float32):
            t = self.n
            higher = row > self.top
            self.top[higher] = row[higher]
            at = row == self.top
            self.start[higher] = t
            self._close(np.flatnonzero(~at & (self.start >= 0)), t)
            self.start[~at] = -1
            self.start[at & (self.start < 0)] = t
            self.n += 1

    def frames(self, layout: TactileLayout, lo: np.ndarray, stuck: np.ndarray) -> dict[PadLayout, np.ndarray]:
        """Per pad, the frames where one of its taxel values holds its highest reading (above zero) for
        :data:`SATURATED_RUN_S` or more. Columns that never change (``lo``: the lowest readings), the pads'
        headers and the frames where a whole pad is stuck (``stuck`` (pads, n), see :func:`mark_repeats`) are
        left out."""
        self._close(np.flatnonzero(self.start >= 0), self.n)
        self.start[:] = -1
        live = np.isfinite(self.top) & (self.top > 0) & (self.top > lo)
        for pad in layout.pads:
            if pad.taxels is not None:
                live[pad.offset : pad.offset + HEADER_WIDTH] = False  # header counts and totals: not readings
        out = {}
        for p, pad in enumerate(layout.pads):
            mask = np.zeros(self.n, bool)
            for columns, first, last, value in self.runs:
                keep = (columns >= pad.offset) & (columns < pad.offset + pad.width) & live[columns]
                keep &= value == self.top[columns]  # at the final highest reading
                for a, b in zip(first[keep], last[keep], strict=True):
                    mask[a : b + 1] = True
            mask &= ~stuck[p]
            if mask.any():
                out[pad] = np.flatnonzero(mask)
        return out
