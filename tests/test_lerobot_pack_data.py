"""pack_data: a shard episode's rows renumbered; packed data files by LeRobot's size rule, one row group each."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from robopaint_studio.export.lerobot.pack_data import PackedDataWriter, parquet_size_mb, renumbered_episode
from tests.lerobot_shards import EpisodeSpec, write_shard


@pytest.fixture(scope="module")
def shard(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_shard(tmp_path_factory.mktemp("s") / "shard", [EpisodeSpec(0, 30), EpisodeSpec(1, 20)])


def test_renumbered_episode(shard: Path) -> None:
    path = shard / "data/chunk-000/file-001.parquet"
    t = renumbered_episode(path, source_episode=1, length=20, episode_index=7, start=500,
                           task_map=np.array([4, 2]))  # fmt: skip
    assert t.column("episode_index").to_pylist() == [7] * 20
    assert t.column("index").to_pylist() == list(range(500, 520))
    assert t.column("task_index").to_pylist() == [2] * 20  # the shard's task 1 is the merged task 2
    assert t.column("frame_index").to_pylist() == list(range(20))
    src = pq.read_table(path)
    assert t.column("observation.state").to_pylist() == src.column("observation.state").to_pylist()
    assert t.schema.field("observation.state").type.value_field.name == "item"


def test_rows_of_another_episode_are_refused(shard: Path) -> None:
    with pytest.raises(ValueError, match="file-001.parquet: expected the 20 frames 0..19 of episode 0"):
        renumbered_episode(shard / "data/chunk-000/file-001.parquet", source_episode=0, length=20,
                           episode_index=0, start=0, task_map=np.array([0, 1]))  # fmt: skip


def test_packed_writer_sizes_match_lerobots_measure(shard: Path, tmp_path: Path) -> None:
    path = shard / "data/chunk-000/file-000.parquet"
    one = parquet_size_mb(pq.read_metadata(path))
    w = PackedDataWriter(tmp_path, limit_mb=2.5 * one, chunks_size=1000)
    where, counted = [], []
    for e in range(3):
        t = renumbered_episode(path, source_episode=0, length=30, episode_index=e, start=30 * e,
                               task_map=np.array([0, 1]))  # fmt: skip
        where.append(w.add(t, source_mb=one))
        counted.append(w.packer.current_mb)
    w.close()
    assert where == [(0, 0), (0, 0), (0, 1)] and w.files == ["data/chunk-000/file-000.parquet",
                                                             "data/chunk-000/file-001.parquet"]  # fmt: skip
    md = pq.read_metadata(tmp_path / w.files[0])
    assert md.num_row_groups == 2 and md.num_rows == 60
    # what the packer counted for the file is what LeRobot would measure on it
    assert counted[1] == pytest.approx(parquet_size_mb(md), rel=1e-12)
    assert pq.read_table(tmp_path / w.files[1]).column("index").to_pylist() == list(range(60, 90))
