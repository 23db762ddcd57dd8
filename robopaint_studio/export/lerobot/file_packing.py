"""Which v3.0 file each episode goes into when episodes are packed by size: LeRobot's rule (``aggregate.py``,
``aggregate_data`` / ``aggregate_videos``).

The first episode opens ``chunk-000/file-000``. Each later episode is appended to the current file unless the
current file's size plus the episode's own size reaches the limit (``dst + src >= limit``), in which case it opens
the next file (:func:`~.layout.next_chunk_file`). An episode is never split, so an episode larger than the limit
still gets a file, alone unless it is the first of one. Sizes are in MiB (bytes / 1024²), as LeRobot measures
them: a parquet file by the uncompressed size of its column chunks, an MP4 by its size on disk.

What the current file holds is counted as its episodes' written sizes: for data, the size of each episode's row
group, which is what LeRobot measures on the written file (column chunks are encoded per row group); for
videos, the sum of the episodes' MP4 sizes (LeRobot measures the joined file, which has one index instead of
several, so a few hundred bytes less per episode: a file may close that much earlier than LeRobot's would).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .layout import next_chunk_file

__all__ = ["FilePacker", "MIB"]

MIB = 1024.0**2


@dataclass
class FilePacker:
    """Places episodes one after the other into numbered files of at most ``limit_mb`` (LeRobot's rule)."""

    #: the size limit in MiB of one file (``data_files_size_in_mb`` or ``video_files_size_in_mb``)
    limit_mb: float
    #: files per chunk folder (``chunks_size``)
    chunks_size: int
    #: the (chunk_index, file_index) of the file being filled; None before the first episode
    current: tuple[int, int] | None = None
    #: the size in MiB of what the current file holds so far
    current_mb: float = 0.0
    #: how many episodes each file got, in file order
    episodes_per_file: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.limit_mb > 0:
            raise ValueError(f"a file size limit must be > 0 MiB, not {self.limit_mb}")
        if self.chunks_size < 1:
            raise ValueError(f"chunks_size must be >= 1, not {self.chunks_size}")

    def place(self, source_mb: float, written_mb: float | None = None) -> tuple[int, int]:
        """The (chunk_index, file_index) of an episode whose source file is ``source_mb`` MiB (what LeRobot
        compares with the limit); ``written_mb``: what it adds to the file it goes into (default: the same)."""
        if self.current is None:
            self.current = (0, 0)
            self.episodes_per_file.append(0)
        elif self.current_mb + source_mb >= self.limit_mb:
            self.current = next_chunk_file(*self.current, self.chunks_size)
            self.current_mb = 0.0
            self.episodes_per_file.append(0)
        self.current_mb += source_mb if written_mb is None else written_mb
        self.episodes_per_file[-1] += 1
        return self.current
