"""Shards under ``OUT/.batch/shards``: built under a partial name, committed by one rename; a committed shard is
found as it is, another try's partial ones are removed, and a second commit of the same shard keeps the first."""

from __future__ import annotations

from pathlib import Path

from robopaint_studio.export.episode_shards import (
    attempts_file,
    commit_shard,
    committed_shard,
    flat_name,
    new_shard_folder,
    remove_partial_shards,
    shard_name,
    shards_dir,
)


def test_names_are_one_file_name_per_episode_and_export() -> None:
    assert flat_name("sub/episode_000001_glove.hdf5") == "sub--episode_000001_glove"
    assert shard_name("a.h5", "0123abcd") == "a-0123abcd"
    assert shard_name("a.hdf5", "0123abcd") != shard_name("a.hdf5", "ffff0000")
    assert attempts_file(Path("/o"), "sub/x.hdf5") == Path("/o/.batch/attempts/sub--x.pids")


def test_a_shard_is_seen_only_once_committed(tmp_path: Path) -> None:
    name = shard_name("episode_000001.hdf5", "0123abcd")
    partial = new_shard_folder(tmp_path, name)
    (partial / "manifest.json").write_text("{}")
    assert partial.parent == shards_dir(tmp_path) and committed_shard(tmp_path, name) is None
    final = commit_shard(partial, tmp_path, name)
    assert final == committed_shard(tmp_path, name) and (final / "manifest.json").read_text() == "{}"
    assert not partial.exists()


def test_partial_shards_of_dead_tries_are_removed_and_a_second_commit_keeps_the_first(tmp_path: Path) -> None:
    name = shard_name("episode_000001.hdf5", "0123abcd")
    dead = [new_shard_folder(tmp_path, name) for _ in range(2)]
    other = new_shard_folder(tmp_path, shard_name("episode_000002.hdf5", "0123abcd"))
    for d in dead:
        (d / "data.parquet").write_bytes(b"half")
    assert sorted(remove_partial_shards(tmp_path, name)) == sorted(dead)
    assert not any(d.exists() for d in dead) and other.exists()  # another episode's try is left alone
    first = new_shard_folder(tmp_path, name)
    (first / "manifest.json").write_text("first")
    commit_shard(first, tmp_path, name)
    late = new_shard_folder(tmp_path, name)
    (late / "manifest.json").write_text("late")
    kept = commit_shard(late, tmp_path, name)
    assert (kept / "manifest.json").read_text() == "first" and not late.exists()
