"""layout: the v3.0 file sequence (LeRobot's update_chunk_file_indices) and where a writer's episode is."""

from __future__ import annotations

from robopaint_studio.export.lerobot import DatasetLayout, VideoSpan, next_chunk_file


def test_next_chunk_file_rolls_over_at_chunks_size() -> None:
    seq = [(0, 0)]
    for _ in range(4):
        seq.append(next_chunk_file(*seq[-1], 2))
    assert seq == [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0)]


def test_own_files_placement_matches_the_paths() -> None:
    layout = DatasetLayout("v3.0", chunks_size=3)
    p = layout.own_files_placement(7, 45, fps=30.0, video_keys=["observation.images.front"])
    assert p.data == (2, 1)
    assert layout.data_path(7) == "data/chunk-002/file-001.parquet"
    assert p.videos == {"observation.images.front": VideoSpan(2, 1, 0.0, 1.5)}
