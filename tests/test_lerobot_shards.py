"""load_shards: real shards read and checked; what is missing, damaged or different is named."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from robopaint_studio.export.lerobot import ShardError
from robopaint_studio.export.lerobot.shards import load_shards
from tests.lerobot_shards import TASKS, EpisodeSpec, write_shard


@pytest.fixture(scope="module")
def shard(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_shard(tmp_path_factory.mktemp("s") / "shard", [EpisodeSpec(1, 30), EpisodeSpec(2, 31)])


def test_reads_a_writers_shard(shard: Path) -> None:
    (s,) = load_shards([shard])
    assert s.version == "v3.0" and s.tasks == [TASKS[1], TASKS[2]]
    assert [r["length"] for r in s.records] == [30, 31]
    assert s.video_keys == ["observation.images.front", "observation.images.wrist"]


def test_not_a_dataset(tmp_path: Path) -> None:
    with pytest.raises(ShardError, match=f"shard {tmp_path}: manifest.json is missing"):
        load_shards([tmp_path])


def test_damaged_records_are_named(shard: Path, tmp_path: Path) -> None:
    copy = shutil.copytree(shard, tmp_path / "copy")
    rec = copy / ".export/episodes/episode_000001.json"
    rec.write_text(json.dumps({**json.loads(rec.read_text()), "length": 99}))
    with pytest.raises(ShardError, match="episode_000001.json does not match episode 1"):
        load_shards([copy])


def test_different_features_are_named(shard: Path, tmp_path: Path) -> None:
    other = write_shard(tmp_path / "other", [EpisodeSpec(3, 30)], content={"views": "front only"})
    with pytest.raises(ShardError, match=r"other cannot be merged with .*export settings/content"):
        load_shards([shard, other])


def test_no_shards() -> None:
    with pytest.raises(ShardError, match="no shards"):
        load_shards([])
