"""Benchmark logging an episode to an .rrd: seconds per stage, file size and peak RSS against the budget
(a 30 s episode in <= 20 s and <= 100 MB, videos referenced as MP4 assets), once per ``--video`` mode
(stream copy, or re-encoded for viewers without HEVC: the budget is for copy, the others are reported).

    .venv/bin/python benchmarks/bench_rerun_log.py [EPISODE] [--out OUT.rrd] [--solve] [--no-overlays]
        [--video copy,av1,h264]

Without EPISODE a small sample is generated into a temporary folder first (about a minute).
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

from robopaint_studio.episode import open_episode
from robopaint_studio.logging import log_episode

BUDGET_S_PER_30S = 20.0
BUDGET_MB = 100.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("episode", nargs="?", type=Path)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--solve", action="store_true", help="also retarget and log the DexH13 (solve time counts)")
    ap.add_argument("--no-overlays", action="store_true")
    ap.add_argument("--video", default="copy,av1", help="comma-separated modes of log_episode(video=...)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_rerun_") as tmp:
        path = args.episode
        if path is None:
            from robopaint_studio.sample.generate import SampleOptions, generate_sample

            path = generate_sample(Path(tmp) / "episode_000000_000000_R3_S01_glove.hdf5", SampleOptions(seed=0))
        out = args.out or Path(tmp) / "episode.rrd"
        for mode in args.video.split(","):
            _run(path, out, mode=mode, solve=args.solve, overlays=not args.no_overlays)
    return 0


def _run(path: Path, out: Path, *, mode: str, solve: bool, overlays: bool) -> None:
    with open_episode(path) as ep:
        duration, n, ncam = ep.duration_s, ep.n_frames, sum(c.has_video for c in ep.cameras)
        info: dict = {}
        t0 = time.perf_counter()
        log_episode(ep, out, solution="solve" if solve else None, overlays=overlays, stats=info, video=mode)
        secs = time.perf_counter() - t0
    st = info["stats"]
    size_mb = out.stat().st_size / 1e6
    budget_s = BUDGET_S_PER_30S * max(duration, 1e-9) / 30.0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"--video {mode}")
    print(f"episode   {path.name}: {n} frames, {duration:.1f} s, {ncam} video streams")
    print("stages    " + ", ".join(f"{k} {v:.2f} s" for k, v in st.seconds.items()))
    print(
        f"video     {len(st.video_assets)} as MP4 assets ({', '.join(sorted(set(st.remuxed.values())))}), "
        f"{len(st.image_cameras)} as JPEG frames"
    )
    print(
        f"total     {secs:.2f} s  (budget {budget_s:.1f} s for {duration:.1f} s: "
        f"{'OK' if secs <= budget_s else 'OVER'})"
    )
    print(f"size      {size_mb:.1f} MB  (budget {BUDGET_MB:.0f} MB: {'OK' if size_mb <= BUDGET_MB else 'OVER'})")
    print(f"peak RSS  {rss:.0f} MiB")


if __name__ == "__main__":
    raise SystemExit(main())
