"""Reader and video budgets on a DF-2 episode (issue: foundation).

    python benchmarks/bench_episode.py [EPISODE] [--frames 100]

Without EPISODE it uses (and if needed generates, which takes a while) a ``--full`` sample in the user cache.
Prints: open time (budget <= 0.5 s), index build time per stream, random frame access p50/p95 after indexing
(budgets: <= 40 ms for 1280x720 Matroska, <= 100 ms for 1920x1200 HEVC), thumbnail decode, and resident
memory after opening and reading 100 random frames from 3 cameras (budget <= 400 MB).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def memory_mb(field: str = "VmRSS") -> float:
    """This process's resident memory (``VmRSS``) or its peak (``VmHWM``) in MB."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024
    return float("nan")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("episode", nargs="?", type=Path)
    parser.add_argument("--frames", type=int, default=100, help="random frames per camera")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fresh-index", action="store_true", help="delete cached indexes first")
    parser.add_argument("--no-proxy", dest="proxy", action="store_false", help="skip the MJPEG proxy figures")
    args = parser.parse_args()

    from robopaint_studio.cli import full_sample_path
    from robopaint_studio.paths import cache_dir

    path = args.episode or full_sample_path()
    print(f"episode: {path} ({path.stat().st_size / 1e9:.2f} GB)")
    if args.fresh_index:
        for f in cache_dir("video_index").glob("*"):
            f.unlink()

    from robopaint_studio.episode import open_episode

    rss0 = memory_mb()
    t = time.perf_counter()
    ep = open_episode(path)
    open_s = time.perf_counter() - t
    print(f"open: {open_s * 1000:.0f} ms (budget 500 ms); {ep.n_frames} frames, {len(ep.cameras)} streams; "
          f"extrinsics {ep.extrinsics_probe.describe() if ep.extrinsics_probe else ep.extrinsics_convention}")

    rgb = [c for c in ep.cameras if c.kind == "rgb"]
    rgbd = [c for c in ep.cameras if c.kind == "rgbd" and c.stream == "color"]
    chosen = (rgb[:2] + rgbd[:1]) if rgbd else rgb[:3]
    rng = np.random.default_rng(args.seed)
    for cam in chosen:
        video = cam.video()
        t = time.perf_counter()
        video.ensure_index()
        index_s = time.perf_counter() - t
        cached = getattr(video, "index_from_cache", False)
        n = video.num_frames
        ks = rng.integers(0, n, size=args.frames)
        lat = []
        for k in ks:
            t = time.perf_counter()
            video.frame(int(k))
            lat.append(time.perf_counter() - t)
        lat_ms = np.array(lat) * 1000
        t = time.perf_counter()
        for k in rng.integers(0, n, size=10):
            video.frame(int(k), max_width=320)
        thumb_ms = (time.perf_counter() - t) * 100
        t = time.perf_counter()
        start = int(rng.integers(0, max(1, n - 30)))
        for k in range(start, min(n, start + 30)):
            video.frame(k)
        seq_ms = (time.perf_counter() - t) / 30 * 1000
        budget = 100 if cam.kind == "rgb" else 40
        print(f"{cam.name:<16} {video.codec:<5} {cam.width}x{cam.height} {n} frames | index {index_s * 1000:.0f} ms"
              f"{' (cached)' if cached else ''} | direct random p50 {np.percentile(lat_ms, 50):.1f} ms "
              f"p95 {np.percentile(lat_ms, 95):.1f} ms (budget {budget}) | sequential {seq_ms:.1f} ms/frame | "
              f"thumbnail {thumb_ms:.1f} ms", flush=True)
        if args.proxy:
            t = time.perf_counter()
            proxied = cam.video(proxy=True)
            proxied.wait_proxy()
            build_s = time.perf_counter() - t
            lat = []
            for k in rng.integers(0, n, size=args.frames):
                t = time.perf_counter()
                proxied.frame(int(k))
                lat.append(time.perf_counter() - t)
            lat_ms = np.array(lat) * 1000
            print(f"{'':<16} proxy ready after {build_s:.1f} s (built once into the cache) | proxy random "
                  f"p50 {np.percentile(lat_ms, 50):.1f} ms p95 {np.percentile(lat_ms, 95):.1f} ms (budget {budget})",
                  flush=True)
    print(f"resident memory after opening and reading {args.frames} random frames from {len(chosen)} cameras: "
          f"{memory_mb():.0f} MB now, peak {memory_mb('VmHWM'):.0f} MB (budget 400 MB; {rss0:.0f} MB before opening)")
    ep.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
