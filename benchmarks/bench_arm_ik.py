"""Arm IK budget (issue 5), on one core.

    python benchmarks/bench_arm_ik.py [--frames 900] [--arm ur5] [--fps 30] [--pin CPU]

Targets: the wrist-site FK of a smooth random (sum-of-sines) arm trajectory around the home posture, so every
frame is reachable. Prints ms/frame of :func:`solve_arm_ik` (budget <= 2 ms/frame), the p50 / p95 / max of the
per-frame step, and the mean / max position (mm) and rotation (deg) error.
"""

from __future__ import annotations

import os

# one core: before numpy is imported
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from robopaint_studio.render.arm_ik import ArmIK, ArmIKParams, solve_arm_ik  # noqa: E402
from robopaint_studio.render.robot import WRIST_SITE, RobotScene  # noqa: E402

BUDGET_MS = 2.0


def targets(scene: RobotScene, n: int, fps: float, seed: int = 0) -> np.ndarray:
    """(n, 4, 4) T_world_wrist: FK of a smooth random arm trajectory (rad) around ``scene.home()``."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None] / fps
    amp, freq = rng.uniform(0.2, 0.5, scene.n_arm), rng.uniform(0.05, 0.2, scene.n_arm)
    Q = scene.home() + amp * np.sin(2 * np.pi * freq * t + rng.uniform(0, 2 * np.pi, scene.n_arm))
    m = scene.ik_model
    d = mujoco.MjData(m)
    sid = m.site(WRIST_SITE).id
    T = np.tile(np.eye(4), (n, 1, 1))
    for i, q in enumerate(Q):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        T[i, :3, :3], T[i, :3, 3] = d.site_xmat[sid].reshape(3, 3), d.site_xpos[sid]
    return T


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=900)
    ap.add_argument("--arm", default="ur5")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--pin", type=int, default=None, help="pin to this CPU")
    args = ap.parse_args()
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})

    scene = RobotScene.build(arm=args.arm)
    params = ArmIKParams(fps=args.fps)
    T = targets(scene, args.frames, args.fps)
    solve_arm_ik(scene, T[:30], params=params)  # warm-up (imports, first QP)

    t0 = time.perf_counter()
    traj = solve_arm_ik(scene, T, params=params)
    total = time.perf_counter() - t0
    ms = 1e3 * total / args.frames

    ik = ArmIK(scene, params)
    steps, q = [], traj.q[0]
    for i in range(1, args.frames):
        t1 = time.perf_counter()
        q = ik.step(T[i], q)[0]
        steps.append(1e3 * (time.perf_counter() - t1))
    p50, p95, pmax = np.percentile(steps, [50, 95, 100])

    print(f"arm {args.arm}: {args.frames} frames at {args.fps:g} fps, {scene.n_arm} joints")
    print(f"solve_arm_ik: {ms:.3f} ms/frame ({total:.2f} s total; budget <= {BUDGET_MS} ms/frame: "
          f"{'OK' if ms <= BUDGET_MS else 'OVER'})")  # fmt: skip
    print(f"per-frame step (warm): p50 {p50:.3f} ms, p95 {p95:.3f} ms, max {pmax:.3f} ms")
    print(f"position error: mean {1e3 * traj.pos_err_m.mean():.4f} mm, max {1e3 * traj.pos_err_m.max():.4f} mm")
    print(f"rotation error: mean {np.degrees(traj.rot_err_rad.mean()):.4f} deg, "
          f"max {np.degrees(traj.rot_err_rad.max()):.4f} deg")  # fmt: skip
    print(f"reachable: {traj.reachable.sum()}/{args.frames}")


if __name__ == "__main__":
    main()
