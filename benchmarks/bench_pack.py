"""Benchmark the aggregate step: N one-episode shards (as batch workers write them) packed into one LeRobot v3.0
dataset by ``pack_datasets``.

    .venv/bin/python benchmarks/bench_pack.py [--episodes 100] [--frames 90] [--size 96] [--views 2]
                                              [--data-mb 100] [--video-mb 200]

Prints the time to write the shards (LeRobotWriter, H.264), the pack's time, episodes / s and MB / s through it,
and how many data and video files it wrote (issue 14's budget: <= 5 each for 100 episodes).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from robopaint_studio.export import EpisodeData, HandArrays
from robopaint_studio.export.lerobot import LeRobotWriter, pack_datasets


def _frames(size: int, n: int, seed: int) -> Iterator[np.ndarray]:
    rng = np.random.default_rng(seed)
    tex = rng.integers(0, 255, size=(size, size + 2 * n, 3), dtype=np.uint8)
    for i in range(n):
        yield tex[:, 2 * i : 2 * i + size].copy()


def _episode(seed: int, n: int, size: int, views: int, fps: float) -> EpisodeData:
    rng = np.random.default_rng(seed)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 3] = rng.normal(0, 0.3, (n, 3))
    return EpisodeData(task=f"task {seed % 3}", fps=fps,
                       hands={"right": HandArrays(T_world_wrist=T, q=rng.uniform(-1, 1, (n, 16)))},
                       images={f"cam{v}": _frames(size, n, seed * 10 + v) for v in range(views)})  # fmt: skip


def _size_mb(root: Path) -> float:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file()) / 1024**2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--size", type=int, default=96)
    ap.add_argument("--views", type=int, default=2)
    ap.add_argument("--data-mb", type=float, default=100.0)
    ap.add_argument("--video-mb", type=float, default=200.0)
    args = ap.parse_args()
    fps = 30.0
    work = Path(tempfile.mkdtemp(prefix="bench_pack_"))
    try:
        t0 = time.perf_counter()
        shards = []
        for e in range(args.episodes):
            w = LeRobotWriter(work / "shards" / f"{e:05d}", fps=fps)
            w.add_episode(_episode(e, args.frames, args.size, args.views, fps), source=f"/rec/ep{e:05d}.hdf5",
                          params_hash="bench")  # fmt: skip
            shards.append(w.root)
        t_shards = time.perf_counter() - t0
        in_mb = _size_mb(work / "shards")
        report = pack_datasets(shards=shards, out=work / "packed", data_files_size_in_mb=args.data_mb,
                               video_files_size_in_mb=args.video_mb)  # fmt: skip
        print(f"shards: {args.episodes} x {args.frames} frames x {args.views} views of {args.size} px, "
              f"written in {t_shards:.1f} s ({in_mb:.1f} MB)")  # fmt: skip
        print(f"pack: {report.seconds:.2f} s = {report.episodes / report.seconds:.0f} episodes/s, "
              f"{report.frames / report.seconds:.0f} frames/s, {in_mb / report.seconds:.1f} MB/s")  # fmt: skip
        print(f"files: {report.data_files} data, video per key {report.video_files} "
              f"(limits {args.data_mb:g} / {args.video_mb:g} MB)")  # fmt: skip
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
