"""The open HDF5 file of an episode, shared by every lazy accessor, and frame selections.

:class:`EpisodeSource` wraps h5py errors into :class:`~.errors.EpisodeError` naming the file and the dataset,
and can record what is read (:meth:`EpisodeSource.record_reads`: the reader's laziness made observable).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import h5py
import numpy as np

from .errors import EpisodeError

__all__ = ["EpisodeSource", "Frames", "Read", "normalise_frames"]

#: Frames of an episode: one index, a slice, or indices (any order, repeats allowed).
Frames = slice | np.ndarray | list[int] | int
#: One dataset read: its HDF5 path and the frame selection.
Read = tuple[str, slice | np.ndarray]


def normalise_frames(frames: Frames | None, n: int) -> slice | np.ndarray:
    """``frames`` of an ``n``-frame stream as a bounded slice or an int64 index array; ``IndexError`` when out of
    range (None: all frames; an int ``i``: ``slice(i, i + 1)``)."""
    if frames is None:
        return slice(0, n)
    if isinstance(frames, int):
        if not -n <= frames < n:
            raise IndexError(f"frame {frames} out of range for {n} frames")
        return slice(frames % n, frames % n + 1)
    if isinstance(frames, slice):
        return slice(*frames.indices(n))
    idx = np.asarray(frames, dtype=np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= n):
        raise IndexError(f"frames out of range for {n} frames")
    return idx


class EpisodeSource:
    """The open file ``file`` and its name ``label``; wraps h5py errors with their path."""

    def __init__(self, file: h5py.File, label: str) -> None:
        self.file = file
        self.label = label
        self._recorders: list[list[Read]] = []

    def dataset(self, path: str) -> h5py.Dataset:
        return self.file[path]

    def read(self, path: str, frames: slice | np.ndarray = slice(None), *, expected: str) -> np.ndarray:
        """The rows ``frames`` of dataset ``path``; :class:`EpisodeError` (saying ``expected``) if unreadable."""
        for reads in self._recorders:
            reads.append((path, frames))
        try:
            ds = self.file[path]
            if isinstance(frames, np.ndarray):
                # h5py fancy indexing needs increasing unique indices.
                uniq, inverse = np.unique(frames, return_inverse=True)
                return ds[uniq][inverse] if uniq.size else ds[0:0]
            return ds[frames]
        except (OSError, KeyError, ValueError, TypeError) as exc:
            raise EpisodeError(self.label, path, expected, found=f"an unreadable dataset ({exc})") from exc

    @contextlib.contextmanager
    def record_reads(self) -> Iterator[list[Read]]:
        """Within the block, every :meth:`read` appends ``(path, frames)`` to the list yielded."""
        reads: list[Read] = []
        self._recorders.append(reads)
        try:
            yield reads
        finally:
            self._recorders.remove(reads)

    def close(self) -> None:
        self.file.close()
