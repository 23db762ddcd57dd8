"""Benchmark the folder check (budget: >= 20 episodes/min on this 2-core machine for the 5 s sample, retargeting
included; <= 500 MB peak resident memory per worker).

    .venv/bin/python benchmarks/bench_check.py [--copies 10] [--workers N] [--episode EPISODE]

EPISODE defaults to the bundled sample (5 s, generated into the user cache on first use). Its copies go to a
temporary folder, which is checked as ``robopaint-studio check`` does it (:func:`check_folder` with a review
store, then the three report files), in worker processes. Printed: the whole run's time and episodes per
minute (worker start-up included: what a user waits for), the time per episode as each worker measured it,
its CPU time (which other programs on a shared machine do not inflate, so the capacity of idle cores can be
told on a busy machine) and each worker's peak resident memory (``getrusage`` in the worker, after its last
episode).
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

BUDGET_PER_MIN = 20.0
BUDGET_WORKER_MB = 500.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--copies", type=int, default=10)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--episode", type=Path, default=None)
    args = parser.parse_args()

    from robopaint_studio.cli import bundled_sample_path
    from robopaint_studio.review import ReviewStore, StateDir
    from robopaint_studio.triage import CheckOptions, check_folder, write_csv, write_html, write_json

    source = args.episode or bundled_sample_path()
    with tempfile.TemporaryDirectory(prefix="bench_check_") as tmp:
        folder = Path(tmp) / "episodes"
        folder.mkdir()
        for i in range(args.copies):
            shutil.copy(source, folder / f"episode_{i:03d}_glove.hdf5")
        t0 = time.perf_counter()
        with ReviewStore.open(folder) as store:
            run = check_folder(folder, state=StateDir(folder), store=store, user="bench", workers=args.workers,
                               options=CheckOptions(check_video=True))  # fmt: skip
        out = folder / ".robopaint" / "check"
        out.mkdir(parents=True, exist_ok=True)
        for write in (write_json, write_csv, write_html):
            write(run, out)
        seconds = time.perf_counter() - t0
    failed = [c for c in run.checks if c.error is not None]
    per_min = len(run.checks) / seconds * 60.0
    peak = max((c.worker_peak_rss_mb or 0.0) for c in run.checks)
    each = sorted(c.seconds for c in run.checks)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"episode: {source} ({run.checks[0].frames if run.checks else '?'} frames), {args.copies} copies, "
          f"{run.workers} workers on {cores} cores")  # fmt: skip
    print(f"folder check: {seconds:.1f} s for {len(run.checks)} episodes = {per_min:.1f} episodes/min "
          f"(budget >= {BUDGET_PER_MIN:.0f}) {'OK' if per_min >= BUDGET_PER_MIN else 'OVER BUDGET'}")  # fmt: skip
    print(f"per episode in its worker: median {each[len(each) // 2]:.2f} s, min {each[0]:.2f} s, max {each[-1]:.2f} s")
    print(f"peak RSS per worker: {peak:.0f} MB (budget <= {BUDGET_WORKER_MB:.0f}) "
          f"{'OK' if peak <= BUDGET_WORKER_MB else 'OVER BUDGET'}")  # fmt: skip
    cpu = sorted(float(s) for c in run.checks if isinstance(s := c.summary.get("check_cpu_seconds"), int | float))
    if cpu:
        median = cpu[len(cpu) // 2]
        print(f"CPU per episode in its worker: median {median:.2f} s (all threads of the worker), so {cores} idle "
              f"cores check at most {(cores or 1) * 60.0 / median:.1f} episodes/min (the load of others aside)")
    stages = [c.summary.get("physics_seconds") for c in run.checks]
    physics = sorted(float(s) for s in stages if isinstance(s, int | float))
    if physics:
        print(f"physics replay per episode: median {physics[len(physics) // 2]:.2f} s")
    if failed:
        print(f"{len(failed)} episode(s) failed: {failed[0].error}")


if __name__ == "__main__":
    main()
