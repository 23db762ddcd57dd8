"""The whole ``retarget`` of an episode (issue 3), open -> DF-2R written, on one core.

    python benchmarks/bench_retarget_pipeline.py [EPISODE] [--preset NAME] [--link-cameras] [--pin CPU]

Without EPISODE a 5 s sample (seed 0) is generated into a temporary folder first (not timed). Prints the time
of each stage (open, precompute = models + glove FK/keypoints/forces, solve, tactile synthesis + metrics,
DF-2R write with the cameras copied or linked), the total, the peak memory of the process, and the
per-episode metrics.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import resource  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("episode", nargs="?", type=Path, help="a DF-2 episode (default: generate a 5 s sample)")
    ap.add_argument("--preset", default=None)
    ap.add_argument("--link-cameras", action="store_true")
    ap.add_argument("--duration", type=float, default=5.0, help="seconds of the generated sample")
    ap.add_argument("--pin", type=int, default=None, help="pin the process to this CPU")
    args = ap.parse_args()
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})

    from robopaint_studio.episode import open_episode
    from robopaint_studio.retarget import df2r_path_for, retarget_episode, write_df2r

    with tempfile.TemporaryDirectory(prefix="bench_retarget_") as tmp:
        src = args.episode
        if src is None:
            from robopaint_studio.sample.generate import SampleOptions, generate_sample

            src = Path(tmp) / "episode_000000_000000_R3_S01_glove.hdf5"
            print(f"generating a {args.duration:g} s sample (not timed) ...")
            generate_sample(src, SampleOptions(seed=0, duration_s=args.duration))
        out = Path(tmp) / df2r_path_for(src).name
        size_mb = src.stat().st_size / 1e6
        print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; {src} ({size_mb:.1f} MB)")
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        t0 = time.perf_counter()
        with open_episode(src) as episode:
            t_open = time.perf_counter() - t0
            result = retarget_episode(episode, preset=args.preset)
            t1 = time.perf_counter()
            write_df2r(result, episode, out, link_cameras=args.link_cameras)
            t_write = time.perf_counter() - t1
        total = time.perf_counter() - t0
        rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        n = result.n_frames
        stages = {"open": t_open, **result.seconds, "write": t_write}
        print(
            f"\n{n} frames, {len(result.hands)} hands: total {total:.2f} s ({total / n * 1e3:.2f} ms/frame); "
            + ", ".join(f"{k} {v:.3f} s" for k, v in stages.items())
        )
        print(
            f"DF-2R {out.stat().st_size / 1e6:.1f} MB (cameras {'linked' if args.link_cameras else 'copied'});"
            f" peak memory {rss1:.0f} MB (before the run {rss0:.0f} MB)\n"
        )
        for line in result.summary_lines()[:-1]:
            print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
