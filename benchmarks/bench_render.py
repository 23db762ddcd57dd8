"""Painted preview cost: camera-exact MuJoCo render (RGB + depth + segmentation) composited over a background.

    .venv/bin/python benchmarks/bench_render.py               # 640x480, the sample's MuJoCo scene
    .venv/bin/python benchmarks/bench_render.py --width 1280 --height 800 --frames 40
    .venv/bin/python benchmarks/bench_render.py --episode EPISODE   # also the robot scene through the Painter

The scene is the synthetic sample's (room, table, bottle, two gloves with forearms: a few hundred geoms),
seen through the sample rig's first RGB camera with its distortion, its intrinsics scaled to ``--width``
(the aspect is set by ``--height``: the principal point is scaled per axis). Each timed frame sets a new
scene state (``mj_kinematics``) and renders; the painted step also composites the glove geoms over a
background plate (:func:`robopaint_studio.render.paint.paint`, 1-px feather). Colour MSAA is off by default
(``--offsamples 0``; ``-1`` keeps the model's 4x): the preview's painted edges are feathered anyway.
Budgets: painted <= 60 ms, depth only <= 25 ms (median).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np  # noqa: E402

from robopaint_studio.render.camera import CameraRenderer  # noqa: E402
from robopaint_studio.render.paint import geom_ids_of_bodies, paint, paint_mask  # noqa: E402
from robopaint_studio.sample.render import SceneRenderer  # noqa: E402
from robopaint_studio.sample.rig import make_rig  # noqa: E402
from robopaint_studio.sample.script import SampleScript  # noqa: E402

BUDGET_PAINTED_MS = 60.0
BUDGET_DEPTH_MS = 25.0


def _stats(name: str, seconds: list[float], budget_ms: float | None = None) -> float:
    ms = np.asarray(seconds) * 1e3
    med = float(np.median(ms))
    verdict = "" if budget_ms is None else f"   budget {budget_ms:.0f} ms: {'ok' if med <= budget_ms else 'OVER'}"
    print(f"  {name:<34} median {med:7.2f} ms   p95 {np.percentile(ms, 95):7.2f} ms   (n={len(ms)}){verdict}")
    return med


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--offsamples", type=int, default=0, help="MSAA samples (-1: the model's, 4)")
    ap.add_argument("--episode", default=None, help="a DF-2 episode: also time its robot scene's painted preview")
    args = ap.parse_args()

    rig = make_rig(seed=args.seed, full=False)
    script = SampleScript(seed=args.seed, duration_s=5.0, rig=rig)
    scene = SceneRenderer(rig, script.objects)
    cam = rig.rgb[0]
    base = scene.view(cam)
    K = np.asarray(base.K, dtype=np.float64).copy()
    K[0] *= args.width / cam.width
    K[1] *= args.height / cam.height
    view = dataclasses.replace(base, K=K, width=args.width, height=args.height)
    model, data = scene.model, scene.data
    renderer = CameraRenderer(model, offsamples=None if args.offsamples < 0 else args.offsamples)
    robot = geom_ids_of_bodies(model, ["R_mount", "L_mount"])
    print(
        f"scene: {model.ngeom} geoms ({robot.size} painted), view {args.width}x{args.height}, "
        f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}, offsamples={args.offsamples}"
    )

    # Background plate: the scene with the hands far away (what a clean plate shows).
    times = np.linspace(0.2, 4.8, args.frames)
    scene.set_state(script.state_at(0.0))
    far = data.mocap_pos.copy()
    for name in ("R_mount", "L_mount"):
        data.mocap_pos[model.body(name).mocapid[0]] = [0.0, 0.0, -50.0]
    import mujoco

    mujoco.mj_kinematics(model, data)
    plate = renderer.render(data, view).rgb
    data.mocap_pos[:] = far

    # Warm-up: GL context, remap tables, first-frame driver compilation.
    scene.set_state(script.state_at(1.0))
    renderer.render(data, view, rgb=True, depth=True, segmentation=True)

    t_rgb, t_depth, t_all, t_paint, t_painted = [], [], [], [], []
    for t in times:
        scene.set_state(script.state_at(float(t)))
        t0 = time.perf_counter()
        renderer.render(data, view, rgb=True)
        t1 = time.perf_counter()
        renderer.render(data, view, rgb=False, depth=True)
        t2 = time.perf_counter()
        out = renderer.render(data, view, rgb=True, depth=True, segmentation=True)
        t3 = time.perf_counter()
        paint(plate, out.rgb, paint_mask(out.segmentation, robot))
        t4 = time.perf_counter()
        t_rgb.append(t1 - t0)
        t_depth.append(t2 - t1)
        t_all.append(t3 - t2)
        t_paint.append(t4 - t3)
        t_painted.append(t4 - t2)
    _stats("render rgb", t_rgb)
    _stats("render depth only", t_depth, BUDGET_DEPTH_MS)
    _stats("render rgb + depth + seg", t_all)
    _stats("paint (composite)", t_paint)
    _stats("painted preview (render + paint)", t_painted, BUDGET_PAINTED_MS)
    renderer.close()
    scene.close()
    if args.episode is not None:
        robot_preview(args.episode, args.width, args.height, args.frames)


def robot_preview(path: str, width: int, height: int, n: int) -> None:
    """The workstation's painted preview on an episode: the retargeted hand on the UR5 (arm IK over the
    episode), robot + objects rendered from the first RGB camera's pose and intrinsics scaled to
    ``width`` x ``height``, painted over that camera's clean plate (``render.preview.Painter``)."""
    from robopaint_studio.episode import open_episode
    from robopaint_studio.render.episode_video import replay_on_robot
    from robopaint_studio.render.preview import Painter
    from robopaint_studio.review.sidecar import EpisodeSidecar

    with open_episode(path) as ep:
        _, playback = replay_on_robot(ep, EpisodeSidecar.load(path))
        cam = next(c for c in ep.cameras if c.kind == "rgb")
        base = cam.camera()
        K = np.asarray(base.K, dtype=np.float64).copy()
        K[0] *= width / cam.width
        K[1] *= height / cam.height
        view = dataclasses.replace(base, K=K, width=width, height=height)
        painter = Painter(ep, playback, max_width=width)
        frames = np.linspace(0, ep.n_frames - 1, n).astype(int)
        painter.frame(int(frames[0]), view)  # warm-up: contexts, the clean plate
        t_paint, t_depth = [], []
        for i in frames:
            t0 = time.perf_counter()
            painter.frame(int(i), view)
            t1 = time.perf_counter()
            painter.depth(int(i), view)
            t_paint.append(t1 - t0)
            t_depth.append(time.perf_counter() - t1)
        model = playback.scene.model
        print(f"\nrobot scene of {path}: UR5 + DexH13 + objects + table, {model.ngeom} geoms,"
              f" {cam.name} at {width}x{height}")
        _stats("painted preview (robot, clean plate)", t_paint, BUDGET_PAINTED_MS)
        _stats("depth only (robot scene)", t_depth, BUDGET_DEPTH_MS)
        painter.close()


if __name__ == "__main__":
    main()
