"""Workstation budgets (issue 4), server side, on one episode.

    python benchmarks/bench_workstation.py [EPISODE] [--scrubs 40] [--no-tti]

EPISODE defaults to the bundled sample (generated on first use); run it again on a ``--full`` sample
(``robopaint-studio sample full_glove.hdf5 --full``) for the 640 px and memory figures. Prints:

- time to interactive: from launching ``robopaint-studio serve EPISODE`` (a new process) until it prints that
  it is ready (server listening, episode opened, first frame rendered) (budget <= 3 s on the sample);
- scrub: from a frame request to every visible camera image and the 3D scene updated, at random frames, with
  the cameras' MJPEG proxies built (the workstation's steady state) and before (cold) (budget <= 150 ms for
  4 cameras at 640 px);
- slider edit: from a parameter change to the updated hand in the 3D scene (budget <= 30 ms);
- server memory (RSS) after the scrubs (budget <= 1 GB on --full).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def time_to_interactive(path: Path, port: int) -> float:
    """Seconds from starting ``robopaint-studio serve`` in a new process to its ready line."""
    cmd = [sys.executable, "-m", "robopaint_studio.cli", "serve", str(path), "--port", str(port)]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        for line in proc.stdout:  # type: ignore[union-attr]
            if "robopaint studio: http" in line:
                return time.perf_counter() - t0
        raise RuntimeError(f"serve exited with {proc.wait()} before it was ready")
    finally:
        proc.terminate()
        proc.wait(10)


def stats(xs: list[float]) -> str:
    a = np.array(xs) * 1000
    return f"median {np.median(a):.1f} ms, p95 {np.percentile(a, 95):.1f} ms, max {a.max():.1f} ms"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("episode", type=Path, nargs="?")
    ap.add_argument("--scrubs", type=int, default=40)
    ap.add_argument("--no-tti", action="store_true", help="skip the new-process start-up measurement")
    args = ap.parse_args()
    from robopaint_studio.cli import bundled_sample_path

    path = (args.episode or bundled_sample_path()).resolve()
    print(f"episode {path} ({path.stat().st_size / 1e6:.0f} MB); load average {os.getloadavg()[0]:.2f}")

    from robopaint_studio.app.server import start_studio
    from robopaint_studio.cli import limit_malloc_arenas

    limit_malloc_arenas()  # as `robopaint-studio serve` does

    if not args.no_tti:
        time_to_interactive(path, free_port())  # warm the OS file cache and numba's kernel cache
        runs = [time_to_interactive(path, free_port()) for _ in range(3)]
        figures = ", ".join(f"{t:.2f}" for t in runs)
        print(f"time to interactive (new process): {figures} s (budget <= 3 s on the sample)")

    running = start_studio(path, port=free_port(), user="bench")
    ws, studio = running.workstation, running.workstation.studio
    try:
        print(f"in-process start: {running.seconds:.2f} s; open {studio.current.seconds:.2f} s; RSS {rss_mb():.0f} MB")
        n = studio.current.n_frames
        shown = studio.cameras_shown
        sizes = {k: v.shape[:2] for k, v in ws.last_view.images.items()}
        print(f"cameras shown: {len(shown)} {sizes}")
        rng = np.random.default_rng(0)

        def scrub(frames: np.ndarray) -> tuple[list[float], dict[str, list[float]]]:
            lat, parts = [], {"solve": [], "geometry": [], "images": []}
            for f in frames:
                t0 = time.perf_counter()
                ws.set_frame(int(f))
                ws.flush(60)
                lat.append(time.perf_counter() - t0)
                for k in parts:
                    parts[k].append(ws.last_view.seconds[k])
            return lat, parts

        cold, _ = scrub(rng.integers(0, n, 5))
        print(f"scrub before the proxies are built (first frames): {stats(cold)}")
        t0 = time.perf_counter()
        for name in shown:
            with contextlib.suppress(KeyError):  # a virtual view has no stream
                studio.current.episode.video(name, proxy=True).wait_proxy(600)
        print(f"  (proxies ready after {time.perf_counter() - t0:.1f} s more; RSS {rss_mb():.0f} MB)")
        if studio.job is not None:
            studio.job.wait(600)
        lat, parts = scrub(rng.integers(0, n, args.scrubs))
        print(f"scrub to images + 3D ({len(shown)} cameras): {stats(lat)} (budget <= 150 ms for 4 at 640 px)")
        print("  of which " + ", ".join(f"{k} {np.median(v) * 1000:.1f} ms" for k, v in parts.items()))
        print(f"  RSS after the scrubs {rss_mb():.0f} MB")

        edits = []
        for k in range(10):
            ws.set_frame(int(rng.integers(0, n)))
            ws.flush(60)
            ws.tuning.fields["lambda_dir"].value = 0.01 + 0.002 * (k + 1)
            edits.append(ws.edit_latency)
            ws.flush(60)
        print(f"slider edit to updated hand: {stats(edits)} (budget <= 30 ms)")
        print(f"server memory (RSS): {rss_mb():.0f} MB (budget <= 1024 MB on --full)")
    finally:
        running.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
