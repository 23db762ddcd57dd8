"""Benchmark the export of one episode to LeRobot (budget: <= 20 s for 30 s x 2 views x 224x224 on 2 cores).

    .venv/bin/python benchmarks/bench_export.py [EPISODE] [--views 2] [--size 224] [--fit pad] [--version v3.0]
    .venv/bin/python benchmarks/bench_export.py --synthetic   # the writer alone, on synthetic frames

EPISODE defaults to the ``--full`` sample in the user cache (30 s, generated on first use, which takes long).
The real pipeline is ``export_episodes`` as the CLI runs it: retargeting (both hands, tactile, metrics), the arm
IK, painting each view over its clean plate, H.264 encoding, parquet and metadata. It runs twice: ``cold`` with
an empty cache (clean plates and video indexes computed), then ``warm`` (what a re-export of a reviewed
episode costs). The stage times come from the export's own progress reports.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

BUDGET_S = 20.0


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


def synthetic(args: argparse.Namespace) -> None:
    """The writer alone: two hands, a 6-joint arm, 11 pads and lazily generated frames per view."""
    from robopaint_studio.export import EpisodeData, HandArrays, LeRobotWriter

    n = int(round(args.seconds * 30))
    rng = np.random.default_rng(0)
    hands = {}
    for side in ("right", "left"):
        T = np.tile(np.eye(4), (n, 1, 1))
        T[:, :3, :3] = Rotation.from_rotvec(rng.normal(0, 0.5, (n, 3))).as_matrix()
        T[:, :3, 3] = rng.normal(0, 0.2, (n, 3))
        hands[side] = HandArrays(T_world_wrist=T, q=rng.uniform(-1, 1, (n, 16)))
    data = EpisodeData(
        task="pour the cup",
        fps=30.0,
        hands=hands,
        images={f"view{v}": synth_frames(args.size, n, v) for v in range(args.views)},
        T_world_robotbase=np.eye(4),
        arm_q=rng.uniform(-3, 3, (n, 6)),
        arm_joint_names=tuple(f"j{i}" for i in range(6)),
        tactile=rng.uniform(0, 5, (n, 11)),
        tactile_names=tuple(f"pad_{i}" for i in range(11)),
    )
    with tempfile.TemporaryDirectory() as tmp:
        w = LeRobotWriter(Path(tmp) / "ds", fps=30.0, codebase_version=args.version)
        t = time.perf_counter()
        res = w.add_episode(data, source="synthetic", params_hash="bench")
        total = time.perf_counter() - t
    print(f"writer alone, synthetic frames: {res.n_frames} frames x {args.views} views: {total:.2f} s")


def real(args: argparse.Namespace) -> None:
    from robopaint_studio.cli import full_sample_path

    path = Path(args.episode or full_sample_path()).resolve()

    from robopaint_studio.episode import open_episode
    from robopaint_studio.export.run import export_episodes
    from robopaint_studio.render.views import episode_views, has_video
    from robopaint_studio.review.sidecar import EpisodeSidecar

    with open_episode(path) as ep:
        seconds, n = ep.duration_s, ep.n_frames
        views = [v.name for v in episode_views(ep, EpisodeSidecar.load(path)) if has_video(ep, v)][: args.views]
    print(f"episode {path.name}: {seconds:.1f} s, {n} frames; views {', '.join(views)} at {args.size} px ({args.fit})")

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "episodes"
        folder.mkdir()
        try:  # the folder's own file (the catalog refuses symlinks that point out of it)
            os.link(path, folder / path.name)
        except OSError:
            shutil.copy(path, folder / path.name)
        os.environ["ROBOPAINT_CACHE"] = str(Path(tmp) / "cache")  # cold: no clean plates, no video indexes yet
        for run in ("cold", "warm"):
            marks: list[tuple[float, str]] = []

            def progress(stage: str, done: int, total: int, marks: list = marks) -> None:
                if done == total and stage != "episodes":
                    marks.append((time.perf_counter(), stage))

            out = Path(tmp) / f"out_{run}"
            t0 = time.perf_counter()
            report = export_episodes(folder, out, format="lerobot", status=None, views=views, size=args.size,
                                     fit=args.fit, lerobot_version=args.version, progress=progress)  # fmt: skip
            total = time.perf_counter() - t0
            assert list(report.episodes.values()) == ["exported"], report.episodes
            # the packed dataset; its shard (kept under OUT/.batch for re-runs) is about as big again
            size_mb = sum(p.stat().st_size for p in (out / "lerobot").rglob("*") if p.is_file()) / 2**20
            stages, prev = [], t0
            for t, stage in marks:
                stages.append(f"{stage} {t - prev:.2f}")
                prev = t
            stages.append(f"metadata and the rest {t0 + total - prev:.2f}")
            verdict = "OK" if total <= BUDGET_S else "OVER"
            print(f"{run}: export {total:.2f} s ({size_mb:.1f} MiB); budget {BUDGET_S:.0f} s -> {verdict}")
            print("   " + "; ".join(stages))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("episode", nargs="?", type=Path, default=None)
    ap.add_argument("--views", type=int, default=2)
    ap.add_argument("--size", type=int, default=224)
    ap.add_argument("--fit", choices=["pad", "crop", "stretch"], default="pad")
    ap.add_argument("--version", choices=["v3.0", "v2.1"], default="v3.0")
    ap.add_argument("--synthetic", action="store_true", help="time the writer alone on synthetic frames")
    ap.add_argument("--seconds", type=float, default=30.0, help="--synthetic: episode length")
    args = ap.parse_args()
    if args.synthetic:
        synthetic(args)
    else:
        real(args)


if __name__ == "__main__":
    main()
