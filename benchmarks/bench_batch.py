"""Benchmark ``robopaint-studio batch`` (Ray) on this machine, and project it to a cluster.

    .venv/bin/python benchmarks/bench_batch.py [--episodes 8] [--seconds 2] [--size 96] [--rss 10,100]

Prints, against the budgets of issue 14:
- throughput of ``--episodes`` sample episodes (copies of one ``--seconds`` sample, each a real export as
  ``export`` does it: retargeting, physics check, base ranking, arm IK, occlusion, painting, encoding) with 1 and 2
  workers: episodes/min, frames/s, the ratio (budget >= 1.7x);
- an episode's views painted inside its task vs as Ray sub-tasks (``--view-tasks``), 2 views, 2 CPUs: with
  ``--episodes`` episodes and with one;
- the per-episode scheduling overhead: a task's wall time seen by the driver minus its time inside the task
  (budget <= 0.3 s), median and max, first tasks on each fresh worker (its imports) shown apart;
- a 100-episode synthetic export's file counts (budget <= 5 data files, <= 5 video files per view): one-episode
  shards written by the LeRobotWriter a task uses, from synthetic frames, merged by the batch's pack step;
- the driver's peak RSS for a batch of 10 vs 100 episodes (``--rss``; the retarget step only, DF-2R files, so it
  runs in minutes), each in a fresh process, and the driver's CPU time per episode;
- a projection to 100 nodes x 16 cores from those figures (a projection, not a measurement).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

RATIO_BUDGET = 1.7
OVERHEAD_BUDGET_S = 0.3
FILES_BUDGET = 5


def sample(seconds: float) -> Path:
    """A ``seconds`` sample episode (seed 0) in the user cache, generated on first use."""
    from robopaint_studio.paths import cache_dir
    from robopaint_studio.sample.generate import SampleOptions, generate_sample

    path = cache_dir("samples") / f"bench_batch_{seconds:g}s_glove.hdf5"
    if not path.exists():
        print(f"generating a {seconds:g} s sample episode into {path} ...", flush=True)
        generate_sample(path, SampleOptions(seed=0, duration_s=seconds))
    return path


@contextmanager
def users_cache_after() -> Iterator[None]:
    """The user's cache again once the block (which runs batches on caches of their own) is done: the sample
    episode is there."""
    cache = os.environ.get("ROBOPAINT_CACHE")
    try:
        yield
    finally:
        if cache is None:
            os.environ.pop("ROBOPAINT_CACHE", None)
        else:
            os.environ["ROBOPAINT_CACHE"] = cache


def _import_task() -> None:
    """What a worker imports for its first episode (done once per worker process)."""
    import robopaint_studio.batch.task  # noqa: F401


def folder_of(src: Path, folder: Path, n: int, *, based: bool) -> Path:
    """``n`` approved copies of ``src``; ``based``: the robot base placed in each sidecar (no base ranking)."""
    from tests.batch_folder import episode_name, make_folder

    if based:
        return make_folder(src, folder, [episode_name(i) for i in range(n)])
    from robopaint_studio.review.store import ReviewStore

    folder.mkdir(parents=True)
    with ReviewStore.open(folder) as store:
        for i in range(n):
            shutil.copy(src, folder / episode_name(i))
            store.set_status(episode_name(i), "approved", user="bench")  # its preset
    return folder


def timed_batch(tmp: Path, folder: Path, label: str, *, workers: int, **options: object) -> tuple[float, object]:
    """``run_batch`` of ``folder`` (export step) on a fresh local Ray of ``workers`` CPUs: (wall s, report).

    Ray's start and each worker's first imports are timed apart from the batch; the per-episode cache is cold
    (clean plates, object colours: else a run reuses the one before's), the objects' convex pieces kept
    (computed once per object, shared by a whole collection)."""
    import ray

    from robopaint_studio.batch import run_batch
    from robopaint_studio.paths import cache_dir

    convex = cache_dir("convex")
    os.environ["ROBOPAINT_CACHE"] = str(tmp / f"cache-{label}")
    shutil.copytree(convex, cache_dir("convex"), dirs_exist_ok=True)
    t0 = time.perf_counter()
    ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False)
    warm = ray.remote(_import_task)
    ray.get([warm.remote() for _ in range(workers)])
    print(f"{label}: Ray started and its workers' imports done in {time.perf_counter() - t0:.1f} s "
          "(not counted below)")  # fmt: skip
    t0 = time.perf_counter()
    try:
        report = run_batch(path=folder, out=tmp / f"out-{label}", steps=("export",), workers=workers,
                           **options)  # type: ignore[arg-type]  # fmt: skip
    finally:
        ray.shutdown()
    assert not report.failed, {k: report.episodes[k].error for k in report.failed}
    return time.perf_counter() - t0, report


def throughput(args: argparse.Namespace, tmp: Path) -> None:
    src = sample(args.seconds)
    folder = folder_of(src, tmp / "episodes", args.episodes, based=False)
    rates = {}
    for workers in (1, 2):
        wall, report = timed_batch(tmp, folder, f"{workers} worker(s)", workers=workers, size=args.size)
        frames = report.totals()["frames"]
        rates[workers] = (60 * args.episodes / wall, frames / wall)
        inside = [o.seconds for o in report.episodes.values()]
        cores = sum(o.cpu_seconds for o in report.episodes.values()) / sum(inside)
        print(f"{workers} worker(s): {args.episodes} episodes, {frames} frames in {wall:.1f} s (plan and pack "
              f"included; pack {report.pack['seconds'] if report.pack else 0:.1f} s): {rates[workers][0]:.2f} "
              f"episodes/min, {rates[workers][1]:.1f} frames/s; per episode inside its task: median "
              f"{statistics.median(inside):.1f} s, using {cores:.2f} CPUs on average")  # fmt: skip
        if workers == 2:
            order = sorted(report.episodes.values(), key=lambda o: o.wall_seconds - o.seconds)
            over = [o.wall_seconds - o.seconds for o in report.episodes.values()]
            ok = statistics.median(over) <= OVERHEAD_BUDGET_S
            print(f"scheduling overhead per episode (driver's wall - inside the task): median "
                  f"{statistics.median(over):.3f} s, max {max(over):.3f} s ({order[-1].episode}) "
                  f"(budget <= {OVERHEAD_BUDGET_S} s){'' if ok else '  OVER'}")  # fmt: skip
            args.task_seconds = statistics.median(inside)
            args.overhead = statistics.median(over)
    ratio = rates[2][0] / rates[1][0]
    print(f"2 workers / 1 worker: {ratio:.2f}x (budget >= {RATIO_BUDGET}x){'' if ratio >= RATIO_BUDGET else '  OVER'}")
    args.per_worker_eps_min = rates[2][0] / 2
    args.frames_per_episode = rates[2][1] / rates[2][0] * 60


def views_compare(args: argparse.Namespace, tmp: Path) -> None:
    """An episode's views inside its task vs as Ray sub-tasks (``--view-tasks``), with 2 CPUs: ``--episodes``
    episodes (every CPU busy with episodes), and one episode (CPUs free beside it)."""
    views = [v for v in args.views.split(",") if v]
    src = sample(args.seconds)
    for n in (args.episodes, 1):
        folder = folder_of(src, tmp / f"views{n}" / "episodes", n, based=False)
        walls = {}
        for view_tasks in (False, True):
            how = "views as sub-tasks" if view_tasks else "views inside the task"
            wall, report = timed_batch(tmp, folder, f"{n} episode(s), {how}", workers=2, size=args.size,
                                       views=views, view_tasks=view_tasks)  # fmt: skip
            walls[view_tasks] = wall
            print(f"{n} episode(s) x {len(views)} views, 2 CPUs, {how}: {wall:.1f} s, "
                  f"{60 * n / wall:.2f} episodes/min")  # fmt: skip
        print(f"{n} episode(s): sub-tasks / inside: {walls[False] / walls[True]:.2f}x the throughput")


def synthetic_shards(tmp: Path, n: int, seconds: float, size: int) -> list[Path]:
    """``n`` one-episode shards from synthetic frames (``seconds`` at 30 fps, one ``size`` px view)."""
    from robopaint_studio.export import EpisodeData, HandArrays, LeRobotWriter

    frames = int(round(seconds * 30))
    shards = []
    for e in range(n):
        rng = np.random.default_rng(e)
        hands = {}
        for side in ("right", "left"):
            T = np.tile(np.eye(4), (frames, 1, 1))
            T[:, :3, 3] = rng.normal(0, 0.2, (frames, 3))
            hands[side] = HandArrays(T_world_wrist=T, q=rng.uniform(-1, 1, (frames, 16)))
        images = {"view0": (rng.integers(0, 255, (size, size, 3), dtype=np.uint8) for _ in range(frames))}
        data = EpisodeData(task="pour the cup", fps=30.0, hands=hands, images=images, T_world_robotbase=np.eye(4),
                           arm_q=rng.uniform(-3, 3, (frames, 6)), arm_joint_names=tuple(f"j{i}" for i in range(6)),
                           tactile=rng.uniform(0, 5, (frames, 11)),
                           tactile_names=tuple(f"pad_{i}" for i in range(11)))  # fmt: skip
        root = tmp / "shards" / f"episode_{e:06d}"
        LeRobotWriter(root, fps=30.0).add_episode(data, source=f"synthetic/{e:06d}", params_hash="bench")
        shards.append(root)
    return shards


def file_counts(tmp: Path, size: int) -> float:
    """Print the file counts of a packed 100-episode synthetic export; returns the pack's seconds per episode."""
    from robopaint_studio.export.lerobot import pack_datasets

    t0 = time.perf_counter()
    shards = synthetic_shards(tmp, 100, 2.0, size)
    t1 = time.perf_counter()
    packed = pack_datasets(shards=shards, out=tmp / "packed")
    mb = sum(p.stat().st_size for p in (tmp / "packed").rglob("*") if p.is_file()) / 2**20
    worst = max(packed.video_files.values())
    ok = packed.data_files <= FILES_BUDGET and worst <= FILES_BUDGET
    print(f"100-episode synthetic export (2 s x 30 fps, 1 view at {size} px; shards {t1 - t0:.1f} s, pack "
          f"{packed.seconds:.1f} s, {mb:.1f} MB): {packed.episodes} episodes, {packed.data_files} data file(s), "
          f"video files per view {packed.video_files} (budget <= {FILES_BUDGET} each){'' if ok else '  OVER'}")
    return packed.seconds / packed.episodes


def driver_rss(n: int, seconds: float, tmp: Path) -> dict[str, float]:
    """A batch of ``n`` episodes (retarget step) run by a fresh process: its driver's peak RSS, plan time and CPU
    time (the folder is made here, so the child's memory is the driver's alone)."""
    folder = folder_of(sample(seconds), tmp / f"rss{n}" / "episodes", n, based=True)
    out = subprocess.run([sys.executable, __file__, "--driver-child", str(folder)], capture_output=True, text=True,
                         cwd=REPO, check=True)  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def driver_child(folder: Path) -> None:
    from robopaint_studio.batch import run_batch

    t0 = time.perf_counter()
    report = run_batch(path=folder, out=folder.parent / "out", steps=("retarget",), workers=2)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"episodes": len(report.episodes), "failed": len(report.failed), "peak_rss_mb": peak,
                      "plan_s": report.plan_seconds, "loop_cpu_s": report.driver_cpu_seconds, "wall_s": wall}))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=8)
    p.add_argument("--seconds", type=float, default=2.0, help="length of the sample episode (s)")
    p.add_argument("--size", type=int, default=96, help="the painted view's size (px)")
    p.add_argument("--views", default="RGB_Camera0,RGB_Camera2", help="the views of the views comparison")
    p.add_argument("--rss", default="10,100", help="episode counts whose driver RSS is measured")
    p.add_argument("--skip", default="", help="comma-separated parts to skip: throughput,views,files,rss")
    p.add_argument("--driver-child", type=Path, default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.driver_child is not None:
        driver_child(args.driver_child)
        return
    skip = set(args.skip.split(","))
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    args.per_worker_eps_min = args.task_seconds = args.overhead = args.frames_per_episode = float("nan")
    with tempfile.TemporaryDirectory() as tmp:
        if "throughput" not in skip:
            with users_cache_after():
                throughput(args, Path(tmp) / "throughput")
        if "views" not in skip:
            with users_cache_after():
                views_compare(args, Path(tmp) / "views")
        args.pack_per_episode = float("nan")
        if "files" not in skip:
            args.pack_per_episode = file_counts(Path(tmp) / "files", 64)
        per_episode_cpu = plan_per_episode = float("nan")
        if "rss" not in skip:
            runs = [driver_rss(int(n), args.seconds, Path(tmp)) for n in args.rss.split(",")]
            for r in runs:
                n = r["episodes"]
                print(f"driver, {n:.0f} episodes (retarget step, 2 workers): peak RSS {r['peak_rss_mb']:.0f} MB; plan "
                      f"{r['plan_s']:.1f} s ({r['plan_s'] / n * 1000:.0f} ms/episode); CPU while the tasks ran "
                      f"{r['loop_cpu_s']:.2f} s ({r['loop_cpu_s'] / n * 1000:.1f} ms/episode); wall "
                      f"{r['wall_s']:.0f} s, failed {r['failed']:.0f}")  # fmt: skip
            if len(runs) >= 2:
                a, b = runs[0], runs[-1]
                print(f"driver peak RSS {b['episodes']:.0f} vs {a['episodes']:.0f} episodes: "
                      f"{b['peak_rss_mb'] - a['peak_rss_mb']:+.0f} MB ({b['peak_rss_mb'] / a['peak_rss_mb']:.2f}x)")
                per_episode_cpu = b["loop_cpu_s"] / b["episodes"]
                # the plan's files are read by Ray tasks on the 2 CPUs: CPU-seconds per episode, spread over a
                # cluster's CPUs as the episodes are
                plan_per_episode = 2 * b["plan_s"] / b["episodes"]
    cores, n = 100 * 16, 10_000
    cluster = cores * args.per_worker_eps_min
    cap = 60.0 / per_episode_cpu if per_episode_cpu > 0 else float("inf")
    rate = min(cluster, cap)
    print(f"PROJECTION (not measured) to 100 nodes x 16 cores: {cores} workers x {args.per_worker_eps_min:.2f} "
          f"episodes/min per worker (as measured with 2 here) = {cluster:.0f} episodes/min "
          f"({cluster * args.frames_per_episode / 60:.0f} frames/s); the driver's CPU per result, "
          f"{per_episode_cpu * 1000:.1f} ms, caps it at {cap:.0f} episodes/min; scheduling overhead "
          f"{args.overhead:.3f} s per {args.task_seconds:.1f} s task "
          f"({100 * args.overhead / max(args.task_seconds, 1e-9):.1f} % of a worker). {n:,} such episodes: plan "
          f"{n * plan_per_episode / cores / 60:.2f} min ({plan_per_episode * 1000:.0f} CPU-ms per episode, in Ray "
          f"tasks over the {cores} CPUs) + tasks {n / max(rate, 1e-9):.1f} "
          f"min + pack (serial, {args.pack_per_episode * 1000:.0f} ms/episode of these small views) "
          f"{n * args.pack_per_episode / 60:.1f} min")  # fmt: skip


if __name__ == "__main__":
    main()
