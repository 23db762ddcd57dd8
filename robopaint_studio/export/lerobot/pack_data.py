"""The frame tables of a merged dataset: each shard episode's rows with ``episode_index``, ``index`` and
``task_index`` rewritten for the merged dataset (``frame_index`` and ``timestamp`` stay per episode, as LeRobot
has them), and v3.0's packed data files, filled episode after episode up to ``data_files_size_in_mb``
(:class:`~.file_packing.FilePacker`), one row group per episode (as LeRobot's aggregate writes them).

One episode's rows are in memory at a time.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .file_packing import MIB, FilePacker
from .layout import PATHS

__all__ = ["PackedDataWriter", "parquet_size_mb", "renumbered_episode"]


def parquet_size_mb(metadata: pq.FileMetaData) -> float:
    """A parquet file's size as LeRobot measures it (``get_parquet_file_size_in_mb``): the uncompressed size of
    all its column chunks, in MiB."""
    total = 0
    for g in range(metadata.num_row_groups):
        rg = metadata.row_group(g)
        total += sum(rg.column(c).total_uncompressed_size for c in range(rg.num_columns))
    return total / MIB


def _as_written(table: pa.Table) -> pa.Table:
    """``table`` with the list columns' value field named as :func:`~.data.fixed_size_list` names it ("item"; a
    parquet reader names it "element"), so a rewritten file has the writer's schema, byte for byte."""
    fields = []
    for f in table.schema:
        if pa.types.is_fixed_size_list(f.type):
            f = f.with_type(pa.list_(f.type.value_field.with_name("item"), f.type.list_size))
        fields.append(f)
    return table.cast(pa.schema(fields, metadata=table.schema.metadata))


def renumbered_episode(
    path: Path, *, source_episode: int, length: int, episode_index: int, start: int, task_map: np.ndarray
) -> pa.Table:
    """The rows of episode ``source_episode`` (``length`` frames) of the data file ``path`` as episode
    ``episode_index`` of the merged dataset whose first frame is its ``start``-th; ``task_map[old]`` is the merged
    task index of the shard's task ``old``. ValueError naming the file when its rows are not that episode's."""
    table = _as_written(pq.read_table(path))
    names = table.column_names
    for col in ("episode_index", "index", "task_index", "frame_index"):
        if col not in names:
            raise ValueError(f"{path}: no {col!r} column")
    episodes = table.column("episode_index").to_numpy()
    frames = table.column("frame_index").to_numpy()
    if table.num_rows != length or not (episodes == source_episode).all() or not (frames == np.arange(length)).all():
        raise ValueError(f"{path}: expected the {length} frames 0..{length - 1} of episode {source_episode}, got "
                         f"{table.num_rows} rows of episodes {sorted(set(episodes.tolist()))[:5]}")  # fmt: skip
    old_tasks = table.column("task_index").to_numpy()
    if old_tasks.size and (old_tasks.min() < 0 or old_tasks.max() >= len(task_map)):
        raise ValueError(f"{path}: task_index outside the shard's {len(task_map)} tasks")
    new = {
        "episode_index": np.full(length, episode_index, dtype=np.int64),
        "index": start + np.arange(length, dtype=np.int64),
        "task_index": task_map[old_tasks].astype(np.int64),
    }
    for col, values in new.items():
        i = names.index(col)
        table = table.set_column(i, table.schema.field(i), pa.array(values, type=table.schema.field(i).type))
    return table


class PackedDataWriter:
    """Writes v3.0 data files under ``root`` (``data/chunk-XXX/file-YYY.parquet``), episode after episode,
    starting a new file by LeRobot's size rule (``limit_mb`` MiB, ``chunks_size`` files per chunk)."""

    def __init__(self, root: Path, *, limit_mb: float, chunks_size: int) -> None:
        self.root = root
        self.packer = FilePacker(limit_mb, chunks_size)
        self._writer: pq.ParquetWriter | None = None
        self._file: tuple[int, int] | None = None
        self.files: list[str] = []

    def add(self, table: pa.Table, *, source_mb: float) -> tuple[int, int]:
        """Append one episode's rows (``source_mb``: the size of the shard file it came from); returns the
        (chunk_index, file_index) of the file it went into."""
        buf = io.BytesIO()
        pq.write_table(table, buf, row_group_size=max(1, table.num_rows))
        # a row group's column chunks are encoded on their own: the same size inside the packed file
        written_mb = parquet_size_mb(pq.read_metadata(io.BytesIO(buf.getvalue())))
        where = self.packer.place(source_mb, written_mb)
        if where != self._file:
            self.close()
            rel = PATHS["v3.0"]["data"].format(chunk_index=where[0], file_index=where[1])
            (self.root / rel).parent.mkdir(parents=True, exist_ok=True)
            self._writer = pq.ParquetWriter(self.root / rel, table.schema)
            self._file = where
            self.files.append(rel)
        assert self._writer is not None  # opened above
        self._writer.write_table(table, row_group_size=max(1, table.num_rows))
        return where

    def close(self) -> None:
        """Finish the file being written (the next :meth:`add` opens another)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
