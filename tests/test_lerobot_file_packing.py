"""FilePacker: LeRobot's rule for when an episode starts a new file (dst + src >= limit), chunk roll-over."""

from __future__ import annotations

import pytest

from robopaint_studio.export.lerobot.file_packing import FilePacker


def test_appends_until_the_next_episode_would_reach_the_limit() -> None:
    p = FilePacker(limit_mb=10.0, chunks_size=1000)
    assert [p.place(s) for s in (4.0, 5.0, 1.0, 3.0)] == [(0, 0), (0, 0), (0, 1), (0, 1)]
    # 4 + 5 < 10 shares file 0; 9 + 1 == 10 reaches the limit (>=), so a new file
    assert p.episodes_per_file == [2, 2] and p.current_mb == 4.0


def test_an_episode_over_the_limit_gets_a_file_of_its_own() -> None:
    p = FilePacker(limit_mb=10.0, chunks_size=1000)
    assert [p.place(s) for s in (2.0, 25.0, 1.0)] == [(0, 0), (0, 1), (0, 2)]
    first = FilePacker(limit_mb=10.0, chunks_size=1000)
    assert [first.place(s) for s in (25.0, 1.0)] == [(0, 0), (0, 1)]  # even as the very first episode


def test_written_size_counts_towards_the_file_not_the_source_size() -> None:
    p = FilePacker(limit_mb=10.0, chunks_size=1000)
    p.place(4.0, written_mb=8.0)
    assert p.place(2.0) == (0, 1)  # 8 (written) + 2 >= 10; with the source size 4 it would have shared the file


def test_files_roll_over_into_the_next_chunk() -> None:
    p = FilePacker(limit_mb=1.0, chunks_size=2)
    assert [p.place(5.0) for _ in range(5)] == [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0)]


def test_a_limit_must_be_positive() -> None:
    with pytest.raises(ValueError, match="> 0 MiB"):
        FilePacker(limit_mb=0.0, chunks_size=10)
