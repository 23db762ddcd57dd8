"""concat_mp4: real H.264 MP4s joined by remuxing; frames identical, times continuous; mismatches refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robopaint_studio.export.lerobot import VideoConcatError, concat_mp4
from robopaint_studio.video.encode import VideoEncoder
from tests.lerobot_shards import decode


def _mp4(path: Path, n: int, seed: int, size: tuple[int, int] = (32, 48), fps: float = 30.0) -> Path:
    rng = np.random.default_rng(seed)
    enc = VideoEncoder(path, container="mp4", width=size[1], height=size[0], codec="h264", fps=fps, gop=10,
                       crf=23, preset="ultrafast")  # fmt: skip
    for _ in range(n):
        enc.add(rng.integers(0, 256, (*size, 3), dtype=np.uint8))
    enc.close()
    return path


@pytest.mark.parametrize("fps", [30.0, 25.0])
def test_joined_frames_are_the_sources_at_continuous_times(tmp_path: Path, fps: float) -> None:
    counts = [30, 45, 31]
    sources = [_mp4(tmp_path / f"s{i}.mp4", n, seed=i, fps=fps) for i, n in enumerate(counts)]
    starts = concat_mp4(sources=sources, out=tmp_path / "out.mp4", frame_counts=counts, fps=fps)
    assert starts == [0.0, 30 / fps, 75 / fps]
    joined = decode(tmp_path / "out.mp4")
    expected = [px for s in sources for _, px in decode(s)]
    assert len(joined) == sum(counts) == len(expected)
    for i, ((t, a), b) in enumerate(zip(joined, expected, strict=True)):
        assert t == pytest.approx(i / fps, abs=1e-6)
        np.testing.assert_array_equal(a, b)


def test_different_frame_sizes_are_refused(tmp_path: Path) -> None:
    a = _mp4(tmp_path / "a.mp4", 10, 0)
    b = _mp4(tmp_path / "b.mp4", 10, 1, size=(64, 48))
    with pytest.raises(VideoConcatError, match=r"b\.mp4: codec, frame size"):
        concat_mp4(sources=[a, b], out=tmp_path / "out.mp4", frame_counts=[10, 10], fps=30.0)
    assert not (tmp_path / "out.mp4").exists()


def test_a_wrong_frame_count_is_refused(tmp_path: Path) -> None:
    a = _mp4(tmp_path / "a.mp4", 10, 0)
    with pytest.raises(VideoConcatError, match="10 frames, expected 12"):
        concat_mp4(sources=[a], out=tmp_path / "out.mp4", frame_counts=[12], fps=30.0)
