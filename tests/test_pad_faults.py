"""Stuck and saturated pads found block by block: runs long enough, not shorter, across block boundaries, never
a header count or a pad without contact."""

from __future__ import annotations

import numpy as np

from robopaint_studio.episode.pad_faults import BLOCK, SaturationScan, mark_repeats, stuck_frames
from robopaint_studio.episode.tactile import TactileLayout

N = BLOCK + 100  # runs cross a block boundary
LAYOUT = TactileLayout.from_attributes(["A", "B"], [30 + 3 * 4, 30 + 3 * 4], 2 * 42)


def _rows(seed: int = 0) -> np.ndarray:
    rows = np.random.default_rng(seed).normal(0.0, 0.01, (N, LAYOUT.width)).astype(np.float32)
    rows[:, 0] = rows[:, 42] = 0.0  # header totals
    rows[:, 1] = rows[:, 43] = 3.0  # header counts: constant on purpose (not readings)
    return rows


def _repeats(rows: np.ndarray) -> np.ndarray:
    repeats = np.zeros((len(LAYOUT.pads), N), bool)
    previous = None
    for start in range(0, N, BLOCK):
        block = rows[start : start + BLOCK]
        mark_repeats(block, previous, LAYOUT, repeats, start)
        previous = block[-1]
    return repeats


def test_a_pad_stuck_over_a_run_is_found_across_blocks() -> None:
    rows = _rows()
    rows[BLOCK - 20 : BLOCK + 20, 42:84] = rows[BLOCK - 20, 42:84]  # pad B stuck for 40 frames
    rows[10:30, 42:84] = 0.0  # pad B without contact: exact zeros are no stuck sensor
    repeats = _repeats(rows)
    assert not repeats[0].any()
    assert stuck_frames(repeats[1], 30).tolist() == list(range(BLOCK - 20, BLOCK + 20))
    assert stuck_frames(repeats[1], 41).size == 0  # shorter than asked: not stuck


def test_a_clipped_taxel_is_saturated_a_peak_is_not() -> None:
    rows = _rows(1)
    rows[BLOCK - 3 : BLOCK + 5, 30 + 5] = 9.0  # pad A, a taxel value pinned at its maximum for 8 frames
    rows[50, 42 + 30 + 2] = 9.0  # pad B: one high reading, a peak
    rows[20:30, 30 + 7] = 5.0  # pad A, another taxel: a plateau that a later reading exceeds is no saturation
    rows[200, 30 + 7] = 6.0

    def scan(fps: float) -> dict[str, list[int]]:
        saturation = SaturationScan(LAYOUT.width, fps)
        for start in range(0, N, BLOCK):
            saturation.add(rows[start : start + BLOCK])
        found = saturation.frames(LAYOUT, rows.min(axis=0), _repeats(rows))
        return {pad.name: frames.tolist() for pad, frames in found.items()}

    assert scan(30.0) == {"A": list(range(BLOCK - 3, BLOCK + 5))}
    assert scan(60.0) == {}  # 8 frames are less than 0.2 s at 60 Hz
