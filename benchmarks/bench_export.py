"""Benchmark the LeRobot export on a synthetic episode (budget: <= 20 s for 30 s x 2 views x 224x224 on 2 cores).

    .venv/bin/python benchmarks/bench_export.py --seconds 30 --views 2 --size 224 --version v3.0

Synthetic: two hands (random wrist poses in the DF-2 world, random DexH13 joints), a 6-joint arm, 11 tactile pads
and panning textured frames per view, generated lazily. The figure printed is the writer's wall time (it includes
the lazy frame synthesis, which is also timed alone for reference).
The lead wires the real episode (replay_on_robot + Painter) in place of ``synthetic_episode``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from robopaint_studio.export import EpisodeData, HandArrays, LeRobotWriter


def synth_frames(size: int, n: int, seed: int) -> Iterator[np.ndarray]:
    """(size, size, 3) uint8 frames of a panning texture with a moving bar."""
    rng = np.random.default_rng(seed)
    tex = rng.integers(0, 255, size=(size // 8 + 1, (size + 2 * n) // 8 + 1, 3), dtype=np.uint8)
    tex = np.repeat(np.repeat(tex, 8, 0), 8, 1)
    for i in range(n):
        f = tex[:size, 2 * i : 2 * i + size].copy()
        x0 = (4 * i) % max(1, size - 32)
        f[:, x0 : x0 + 24] = 230
        yield f


def synthetic_episode(seconds: float, fps: float, views: int, size: int) -> EpisodeData:
    n = int(round(seconds * fps))
    rng = np.random.default_rng(0)
    hands = {}
    for side in ("right", "left"):
        T = np.tile(np.eye(4), (n, 1, 1))
        T[:, :3, :3] = Rotation.from_rotvec(rng.normal(0, 0.5, (n, 3))).as_matrix()
        T[:, :3, 3] = rng.normal(0, 0.2, (n, 3))
        hands[side] = HandArrays(T_world_wrist=T, q=rng.uniform(-1, 1, (n, 16)))
    return EpisodeData(
        task="pour the cup",
        fps=fps,
        hands=hands,
        images={f"view{v}": synth_frames(size, n, v) for v in range(views)},
        T_world_robotbase=np.eye(4),
        arm_q=rng.uniform(-3, 3, (n, 6)),
        arm_joint_names=tuple(f"j{i}" for i in range(6)),
        tactile=rng.uniform(0, 5, (n, 11)),
        tactile_names=tuple(f"pad_{i}" for i in range(11)),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--views", type=int, default=2)
    ap.add_argument("--size", type=int, default=224)
    ap.add_argument("--version", choices=["v3.0", "v2.1"], default="v3.0")
    ap.add_argument("--threads", type=int, default=None, help="encoder threads (default: the encoder's choice)")
    args = ap.parse_args()

    n = int(round(args.seconds * args.fps))
    t = time.perf_counter()
    for v in range(args.views):
        for _ in synth_frames(args.size, n, v):
            pass
    synth_s = time.perf_counter() - t

    with tempfile.TemporaryDirectory() as tmp:
        w = LeRobotWriter(Path(tmp) / "ds", fps=args.fps, codebase_version=args.version, encoder_threads=args.threads)
        data = synthetic_episode(args.seconds, args.fps, args.views, args.size)
        t = time.perf_counter()
        res = w.add_episode(data, source="synthetic", params_hash="bench")
        total = time.perf_counter() - t
        size_mb = sum(p.stat().st_size for p in (Path(tmp) / "ds").rglob("*") if p.is_file()) / 2**20
    print(
        f"{args.version}: {res.n_frames} frames x {args.views} views {args.size}x{args.size}: export {total:.2f} s "
        f"(frame synthesis alone {synth_s:.2f} s), {size_mb:.1f} MiB; budget 20 s -> "
        f"{'OK' if total <= 20 else 'OVER'}"
    )


if __name__ == "__main__":
    main()
