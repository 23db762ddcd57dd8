"""A LeRobot dataset's frame table: one parquet file per episode, and the checks its values pass first.

Frame columns: ``observation.state``, ``action``, optional ``observation.tactile`` (each
``fixed_size_list<float32>[d]``, as HF ``datasets`` stores ``Sequence(length=d)``), ``timestamp``
(float32 s = frame_index / fps), ``frame_index``, ``episode_index``, ``index`` (global), ``task_index`` (int64).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from robopaint_studio.atomic import atomic_path

__all__ = ["refuse_non_finite", "fixed_size_list", "write_frames"]


def fixed_size_list(a: np.ndarray) -> pa.FixedSizeListArray:
    """(n, d) float32 rows as ``fixed_size_list<float>[d]`` (what ``datasets`` writes for ``Sequence(length=d)``)."""
    a = np.ascontiguousarray(a, dtype=np.float32)
    return pa.FixedSizeListArray.from_arrays(pa.array(a.reshape(-1), type=pa.float32()), a.shape[1])


def refuse_non_finite(source: str, arrays: dict[str, np.ndarray | None]) -> None:
    """ValueError naming ``source``, the feature and its frames when any of ``arrays`` is not finite."""
    for name, values in arrays.items():
        if values is None:
            continue
        rows = np.flatnonzero(~np.isfinite(np.asarray(values, dtype=np.float64)).all(axis=1))
        if rows.size:
            more = ", ..." if rows.size > 10 else ""
            raise ValueError(f"{source}: {name} is not finite in {rows.size} frame(s) (frames {rows[:10].tolist()}"
                             f"{more}): refused, the dataset statistics would be NaN")  # fmt: skip


def write_frames(
    path: Path,
    state: np.ndarray,
    action: np.ndarray,
    tactile: np.ndarray | None,
    *,
    episode_index: int,
    start: int,
    task_index: int,
    fps: float,
) -> dict[str, np.ndarray]:
    """Write the frame table of episode ``episode_index`` (its first frame is the dataset's ``start``-th) to
    ``path`` (parquet, atomically); returns its numeric columns by name, for the episode's statistics."""
    n = len(state)
    ep = episode_index
    cols: dict[str, pa.Array] = {"observation.state": fixed_size_list(state), "action": fixed_size_list(action)}
    if tactile is not None:
        cols["observation.tactile"] = fixed_size_list(tactile)
    frame_index = np.arange(n, dtype=np.int64)
    timestamp = (frame_index / fps).astype(np.float32)
    cols["timestamp"] = pa.array(timestamp, type=pa.float32())
    cols["frame_index"] = pa.array(frame_index, type=pa.int64())
    cols["episode_index"] = pa.array(np.full(n, ep, dtype=np.int64), type=pa.int64())
    cols["index"] = pa.array(start + frame_index, type=pa.int64())
    cols["task_index"] = pa.array(np.full(n, task_index, dtype=np.int64), type=pa.int64())
    with atomic_path(path) as tmp:
        pq.write_table(pa.table(cols), tmp)

    numeric = {"observation.state": state, "action": action}
    if tactile is not None:
        numeric["observation.tactile"] = tactile
    numeric.update(
        timestamp=timestamp,
        frame_index=frame_index,
        episode_index=np.full(n, ep),
        index=start + frame_index,
        task_index=np.full(n, task_index),
    )
    return numeric
