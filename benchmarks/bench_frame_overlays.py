"""Per-frame cost of the review GUI's overlays on an episode, at random scrub positions (not sequential).

    .venv/bin/python benchmarks/bench_frame_overlays.py                  # the bundled sample (generated once)
    .venv/bin/python benchmarks/bench_frame_overlays.py EP_glove.hdf5 --frames 60 --proxy

Times, per observation frame: ``frame_geometry`` (both hands, objects, a DexH13 pose per hand), decoding 4
camera thumbnails at ``--max-width`` px, composing their overlays, ``render_camera_thumbnail`` (decode +
compose) and ``EpisodeScene.update`` (with the 4 thumbnails on the frustums) on a real viser server with no
client. The DexH13 pose is a fixed mid-range ``q`` at the glove's wrist (the geometry cost does not depend on
it). ``--proxy`` also times the thumbnails served from the MJPEG proxy (built first, untimed).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from robopaint_studio.episode import Episode, open_episode
from robopaint_studio.overlay.compose import (
    OverlayLayers,
    aligned_video_frame,
    compose_camera_view,
    render_camera_thumbnail,
)
from robopaint_studio.overlay.frame_geometry import DexPose, frame_geometry
from robopaint_studio.overlay.overlay_models import OverlayModels


def _stats(name: str, seconds: list[float]) -> None:
    ms = np.asarray(seconds) * 1e3
    print(f"  {name:<40} median {np.median(ms):7.2f} ms   p95 {np.percentile(ms, 95):7.2f} ms   (n={len(ms)})")


def _timed(fn: Callable[[], object]) -> tuple[float, object]:
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def _solution(episode: Episode, models: OverlayModels, frame: int) -> dict[str, DexPose]:
    out = {}
    for side, dex in models.dexh13.items():
        T = episode.hands[side].T_world_wrist(frame)[0]
        if np.isfinite(T).all():
            out[side] = DexPose(0.5 * (dex.lower + dex.upper), T)
    return out


def run(path: Path, *, n_frames: int, max_width: int, proxy: bool, seed: int) -> None:
    import viser

    from robopaint_studio.app.scene import EpisodeScene

    with open_episode(path) as episode:
        cams = [c.name for c in episode.cameras if c.has_video][:4]
        print(f"{path.name}: {episode.n_frames} frames, cameras {', '.join(cams)}, max width {max_width} px")
        t_models, models = _timed(lambda: OverlayModels.for_episode(episode))
        print(f"  OverlayModels.for_episode (once)          {t_models * 1e3:7.1f} ms")
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        try:
            t_scene, scene = _timed(lambda: EpisodeScene(server, episode=episode, models=models))
            print(f"  EpisodeScene(...) (once)                  {t_scene * 1e3:7.1f} ms")
            for name in cams:  # indexes built and decoders warmed outside the timings
                episode.video(name).ensure_index()
            rng = np.random.default_rng(seed)
            frames = [int(i) for i in rng.integers(0, episode.n_frames, n_frames)]
            sol = _solution(episode, models, frames[0])
            views = {name: episode.camera(name).camera() for name in cams}
            t_geom, t_dec, t_comp, t_thumb, t_update, t_total = [], [], [], [], [], []
            for i in frames:
                t0 = time.perf_counter()
                geom = frame_geometry(episode, i, models=models, solution=sol)
                t1 = time.perf_counter()
                t_geom.append(t1 - t0)
                images, dec, comp = {}, 0.0, 0.0
                for name in cams:
                    video = episode.video(name)
                    # the LRU would serve a repeated scrub position; drop it to time a real decode
                    video._lru.clear()
                    video._lru_bytes = 0
                    ta = time.perf_counter()
                    k = aligned_video_frame(episode.camera(name), i)
                    raw = video.frame(min(k, video.num_frames - 1), max_width=max_width)
                    tb = time.perf_counter()
                    images[name] = compose_camera_view(raw, views[name], geom, layers=OverlayLayers())
                    tc = time.perf_counter()
                    dec, comp = dec + (tb - ta), comp + (tc - tb)
                t_dec.append(dec)
                t_comp.append(comp)
                t_thumb.append(dec + comp)
                t2 = time.perf_counter()
                scene.update(geom, camera_images=images)
                t3 = time.perf_counter()
                t_update.append(t3 - t2)
                t_total.append(t3 - t0)
            print("per frame (random scrub positions):")
            _stats("frame_geometry", t_geom)
            _stats(f"decode x{len(cams)} @ {max_width}px", t_dec)
            _stats(f"compose x{len(cams)}", t_comp)
            _stats(f"decode + compose x{len(cams)}", t_thumb)
            _stats("scene.update (+ frustum images)", t_update)
            _stats("total", t_total)
            if proxy:
                for name in cams:
                    episode.video(name, proxy=True).wait_proxy(timeout=600)
                t_proxy = []
                for i in frames:
                    geom = frame_geometry(episode, i, models=models, solution=sol)
                    for name in cams:
                        episode.video(name)._lru.clear()
                        episode.video(name)._lru_bytes = 0
                    t = time.perf_counter()
                    for name in cams:
                        render_camera_thumbnail(episode, name, i, geom, max_width=max_width, proxy=True)
                    t_proxy.append(time.perf_counter() - t)
                print("with the MJPEG proxy:")
                _stats(f"render_camera_thumbnail x{len(cams)}", t_proxy)
        finally:
            server.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("episode", nargs="?", type=Path, help="a DF-2 episode (default: the bundled sample)")
    parser.add_argument("--frames", type=int, default=40, help="random scrub positions to time")
    parser.add_argument("--max-width", type=int, default=640)
    parser.add_argument("--proxy", action="store_true", help="also time thumbnails served from the MJPEG proxy")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.episode is None:
        from robopaint_studio.cli import bundled_sample_path

        args.episode = bundled_sample_path()
    run(args.episode, n_frames=args.frames, max_width=args.max_width, proxy=args.proxy, seed=args.seed)


if __name__ == "__main__":
    main()
