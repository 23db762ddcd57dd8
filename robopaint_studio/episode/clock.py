"""Aligning a camera's own clock to the episode's reference clock (``aligned_timestamp``, microseconds)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Alignment:
    """For each observation frame: the nearest camera frame and the signed residual.

    ``frame``: (n,) int64 camera frame index; ``residual_us``: (n,) int64 camera time minus observation time.
    ``offset_us``: first camera timestamp minus first observation timestamp (negative: the camera starts earlier).
    """

    frame: np.ndarray
    residual_us: np.ndarray
    offset_us: int

    @property
    def max_abs_residual_us(self) -> int:
        return int(np.abs(self.residual_us).max()) if self.residual_us.size else 0


def align_nearest(reference_us: np.ndarray, camera_us: np.ndarray) -> Alignment:
    """Nearest camera frame to each reference time (ties go to the earlier frame).

    Both clocks are (n,) / (m,) int64 microseconds; the camera clock must be non-decreasing.
    """
    ref = np.asarray(reference_us, dtype=np.int64)
    cam = np.asarray(camera_us, dtype=np.int64)
    if cam.size == 0:
        raise ValueError("camera has no timestamps")
    if np.any(np.diff(cam) < 0):
        raise ValueError("camera timestamps are not sorted")
    right = np.clip(np.searchsorted(cam, ref, side="left"), 0, cam.size - 1)
    left = np.clip(right - 1, 0, cam.size - 1)
    pick_left = np.abs(cam[left] - ref) <= np.abs(cam[right] - ref)
    frame = np.where(pick_left, left, right).astype(np.int64)
    offset = int(cam[0] - ref[0]) if ref.size else 0
    return Alignment(frame=frame, residual_us=cam[frame] - ref, offset_us=offset)
