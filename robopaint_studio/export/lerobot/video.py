"""A LeRobot dataset's videos: each view's frames encoded to one MP4 while a sample of them feeds the image
statistics, one worker per view.

Videos: H.264 MP4, yuv420p, the dataset fps, closed GOPs of ``gop`` frames
(:class:`~robopaint_studio.video.encode.VideoEncoder`).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Mapping
from concurrent.futures import Executor, ThreadPoolExecutor
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import Any

import numpy as np

from robopaint_studio.atomic import atomic_path
from robopaint_studio.cpus import cpu_budget
from robopaint_studio.video.encode import VideoEncoder

from ..stats import ImageStatsAccumulator
from ..workers import view_pool

__all__ = ["encode_view", "views_executor"]


def encode_view(
    frames: Iterable[np.ndarray], out: Path, n: int, sample: np.ndarray, encoding: Mapping[str, Any]
) -> tuple[ImageStatsAccumulator, tuple[int, int]]:
    """Encode exactly ``n`` frames to ``out`` (MP4, atomically) with ``encoding`` (VideoEncoder keywords);
    returns (stats of the ``sample`` frames, (H, W)). Module-level so that a worker process can run it."""
    it: Iterator[np.ndarray] = iter(frames)
    want = set(np.asarray(sample).tolist())
    acc = ImageStatsAccumulator()
    try:
        first = np.asarray(next(it))
    except StopIteration:
        raise ValueError(f"{out.name}: no frames") from None
    h, w = first.shape[:2]
    count = 0
    with atomic_path(out) as tmp:
        enc = VideoEncoder(tmp, container="mp4", width=w, height=h, **encoding)
        try:
            frame: np.ndarray | None = first
            while frame is not None:
                if count >= n:
                    raise ValueError(f"{out.name}: more than {n} frames")
                enc.add(frame)
                if count in want:
                    acc.add(frame)
                count += 1
                frame = next(it, None)
        finally:
            enc.close()
        if count != n:
            raise ValueError(f"{out.name}: {count} frames, expected {n}")
    return acc, (int(h), int(w))


def views_executor(
    images: dict[str, Iterable[np.ndarray]], executor: Executor | None
) -> AbstractContextManager[Executor]:
    """Where the views are painted and encoded, one worker each (at most one per core, or per CPU of the
    process's :func:`~robopaint_studio.cpus.cpu_budget`): worker processes when
    every frame source is ``spawnable`` (picklable, e.g. :class:`~robopaint_studio.export.episode.PaintedFrames`;
    ``executor`` when given, else a pool of its own), else threads (OpenCV and x264 release the interpreter)."""
    workers = max(1, min(len(images), cpu_budget() or os.cpu_count() or 1))
    if all(getattr(f, "spawnable", False) for f in images.values()):
        if executor is not None:
            return nullcontext(executor)
        if workers > 1:
            return view_pool(workers)
    return ThreadPoolExecutor(workers)
