"""Rerun column plumbing shared by the episode log: the ``frame`` / ``time`` timelines, per-frame transforms and
time series sent with ``rr.send_columns``, and the conversions Rerun wants (``xyzw`` quaternions, RGBA8)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

__all__ = [
    "frame_column",
    "matrix_to_xyzw",
    "rgba8",
    "send_series",
    "send_transforms",
    "series_names",
    "time_column",
]


def time_column(times_us: np.ndarray) -> rr.TimeColumn:
    """The ``time`` timeline from microseconds since the Unix epoch."""
    return rr.TimeColumn("time", timestamp=np.asarray(times_us, np.int64).astype("datetime64[us]"))


def frame_column(frames: np.ndarray) -> rr.TimeColumn:
    return rr.TimeColumn("frame", sequence=np.asarray(frames, np.int64))


def send_transforms(
    rec: rr.RecordingStream, entity: str, frames: np.ndarray, times_us: np.ndarray, T: np.ndarray
) -> None:
    """Per-frame ``T_world_x`` (k, 4, 4) as Transform3D columns (translation + mat3x3)."""
    if len(frames) == 0:
        return
    rec.send_columns(
        entity,
        indexes=[frame_column(frames), time_column(times_us)],
        columns=rr.Transform3D.columns(translation=T[:, :3, 3], mat3x3=T[:, :3, :3]),
    )


def send_series(
    rec: rr.RecordingStream, entity: str, frames: np.ndarray, times_us: np.ndarray, values: np.ndarray
) -> None:
    """(k, C) values as one Scalars entity with C series per row."""
    values = np.asarray(values, np.float64).reshape(len(frames), -1)
    rec.send_columns(
        entity,
        indexes=[frame_column(frames), time_column(times_us)],
        columns=rr.Scalars.columns(scalars=values.reshape(-1)).partition(np.full(len(frames), values.shape[1])),
    )


def series_names(rec: rr.RecordingStream, entity: str, names: Sequence[str]) -> None:
    rec.log(entity, rr.SeriesLines(names=list(names)), static=True)


def matrix_to_xyzw(R: np.ndarray) -> np.ndarray:
    """(B, 3, 3) rotations -> (B, 4) quaternions ``xyzw`` (Rerun's order)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(np.asarray(R, np.float64).reshape(-1, 3, 3)).as_quat()


def rgba8(rgba: np.ndarray) -> np.ndarray:
    return np.clip(np.round(np.asarray(rgba, np.float64) * 255), 0, 255).astype(np.uint8)
