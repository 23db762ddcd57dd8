"""Benchmark VideoStream on synthetic long-GOP streams (or a real DF-2 dataset).

    .venv/bin/python benchmarks/bench_video.py --frames 300 --gop 250
    .venv/bin/python benchmarks/bench_video.py --episode EP_glove.hdf5 \
        --dataset /dataset/observation/image/RGB_Camera0/data
"""

from __future__ import annotations

import argparse
import random
import resource
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from robopaint_studio.video import index as index_mod
from robopaint_studio.video.encode import VideoEncoder
from robopaint_studio.video.stream import VideoStream


def rss_mb() -> float:
    """Current RSS in MiB (peak from getrusage as a fallback)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def synth_frames(w: int, h: int, n: int, seed: int = 0):
    """A panning textured scene with a moving bright bar: realistic-ish motion for the encoder."""
    rng = np.random.default_rng(seed)
    tex = rng.integers(0, 255, size=(h // 8 + 1, (w + 8 * n) // 8 + 1, 3), dtype=np.uint8)
    tex = np.repeat(np.repeat(tex, 8, 0), 8, 1)
    y = np.arange(h)[:, None]
    for i in range(n):
        f = tex[:h, 4 * i : 4 * i + w].copy()
        f[..., 1] = (f[..., 1].astype(np.uint16) // 2 + (y * 255 // h) // 2).astype(np.uint8)
        x0 = (16 * i) % max(1, w - 64)
        f[:, x0 : x0 + 48] = 240
        yield f


def make_payload(path: Path, codec: str, container: str, w: int, h: int, n: int, gop: int, crf: int) -> str:
    import io

    buf = io.BytesIO()
    t = time.perf_counter()
    with VideoEncoder(buf, codec=codec, container=container, width=w, height=h, fps=30, gop=gop, crf=crf) as enc:
        for f in synth_frames(w, h, n):
            enc.add(f)
    data = np.frombuffer(buf.getvalue(), dtype=np.uint8)
    name = f"/{codec}_{container}"
    with h5py.File(path, "a") as hf:
        hf.create_dataset(name, data=data)
    print(
        f"  encoded {n} frames {w}x{h} {codec}/{container} gop={gop}: {len(data) / 1e6:.1f} MB "
        f"in {time.perf_counter() - t:.1f} s"
    )
    return name


def pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs) * 1e3, q))


def bench(ds: h5py.Dataset, cache: Path, n_random: int, proxy: bool, tag: str) -> None:
    print(f"\n== {tag}")
    before = index_mod.build_count
    t = time.perf_counter()
    vs = VideoStream(ds, cache_dir=cache, lru_frames=0, index_cache=False)
    vs.ensure_index()
    t_index = time.perf_counter() - t
    idx = vs.index
    print(
        f"  {vs.codec} {vs.container} {vs.width}x{vs.height}, {vs.num_frames} frames, "
        f"{len(idx.seek_display)} seek points; index build {t_index * 1e3:.1f} ms "
        f"(builds {index_mod.build_count - before})"
    )
    rng = random.Random(1)
    ks = [rng.randrange(vs.num_frames) for _ in range(n_random)]

    def timed(fn, keys):
        out = []
        for k in keys:
            t0 = time.perf_counter()
            fn(k)
            out.append(time.perf_counter() - t0)
        return out

    def report(name: str, xs: list[float]) -> None:
        print(f"  {name:<34} p50 {pct(xs, 50):7.1f} ms   p95 {pct(xs, 95):7.1f} ms   max {pct(xs, 100):7.1f} ms")

    report(f"random frame ({n_random})", timed(vs.frame, ks))
    seq = timed(vs.frame, range(min(vs.num_frames, 120)))
    report("sequential frame (0..119)", seq[1:])
    report("thumbnail max_width=320 (random)", timed(lambda k: vs.frame(k, max_width=320), ks[:20]))
    print(f"  RSS {rss_mb():.0f} MiB")
    vs.close()
    if proxy:
        t = time.perf_counter()
        vp = VideoStream(ds, cache_dir=cache, lru_frames=0, proxy=True)
        vp.wait_proxy()
        print(
            f"  proxy (MJPEG q90, full size) ready in {time.perf_counter() - t:.1f} s "
            f"(build or cache load), ready={vp.proxy_ready}"
        )
        report("proxy random frame", timed(vp.frame, ks))
        report("proxy thumbnail max_width=320", timed(lambda k: vp.frame(k, max_width=320), ks))
        print(f"  RSS {rss_mb():.0f} MiB")
        vp.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1200)
    ap.add_argument("--rgbd-width", type=int, default=1280)
    ap.add_argument("--rgbd-height", type=int, default=720)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--gop", type=int, default=250)
    ap.add_argument("--crf", type=int, default=28)
    ap.add_argument("--random", type=int, default=50, help="random frames to time")
    ap.add_argument("--no-proxy", action="store_true")
    ap.add_argument("--episode", type=Path, help="a real HDF5 file instead of synthetic streams")
    ap.add_argument("--dataset", action="append", help="HDF5 path of a 1-D uint8 video payload (repeatable)")
    args = ap.parse_args()
    print(f"RSS at start {rss_mb():.0f} MiB")
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        if args.episode:
            with h5py.File(args.episode, "r") as hf:
                for name in args.dataset or []:
                    bench(hf[name], cache, args.random, not args.no_proxy, f"{args.episode.name}:{name}")
            return
        path = Path(tmp) / "bench.hdf5"
        names = [
            make_payload(path, "hevc", "annexb", args.width, args.height, args.frames, args.gop, args.crf),
            make_payload(path, "h264", "matroska", args.rgbd_width, args.rgbd_height, args.frames, args.gop, args.crf),
        ]
        with h5py.File(path, "r") as hf:
            for name in names:
                bench(hf[name], cache, args.random, not args.no_proxy, name)


if __name__ == "__main__":
    main()
