"""replaced_folder: a folder replaced as a whole; failures and killed runs leave the previous one."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from robopaint_studio.export.lerobot.folder_swap import clean_stale_siblings, replaced_folder


def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def test_success_replaces_the_folder(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with replaced_folder(out) as build:
        assert build.parent == out.parent and build != out and not any(build.iterdir())
        (build / "new.txt").write_text("new")
        assert (out / "old.txt").read_text() == "old"  # nothing visible before the block ends
    assert [p.name for p in out.iterdir()] == ["new.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_failure_leaves_the_previous_folder(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with pytest.raises(RuntimeError, match="boom"), replaced_folder(out) as build:
        (build / "half.txt").write_text("half")
        raise RuntimeError("boom")
    assert [p.name for p in out.iterdir()] == ["old.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_killed_build_is_removed_next_time(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    stale = tmp_path / f".out.build-robopaint-{_dead_pid()}"
    stale.mkdir()
    (stale / "partial.parquet").write_bytes(b"x")
    clean_stale_siblings(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_kill_between_the_renames_restores_the_previous_folder(tmp_path: Path) -> None:
    old = tmp_path / f".out.old-robopaint-{_dead_pid()}"
    old.mkdir()
    (old / "old.txt").write_text("old")
    with pytest.raises(RuntimeError), replaced_folder(tmp_path / "out"):
        raise RuntimeError("the next run fails too")
    assert (tmp_path / "out" / "old.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_live_writers_folder_is_left_alone(tmp_path: Path) -> None:
    live = subprocess.Popen(["sleep", "30"])
    try:
        busy = tmp_path / f".out.build-robopaint-{live.pid}"
        busy.mkdir()
        clean_stale_siblings(tmp_path / "out")
        assert busy.is_dir()
    finally:
        live.kill()
        live.wait()
