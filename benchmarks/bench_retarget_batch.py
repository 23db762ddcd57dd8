"""The batched episode solver against the sequential one (issue 3's 900-frame re-solve budget), one core.

    python benchmarks/bench_retarget_batch.py [--frames 900] [--pin CPU]

Same synthetic reachable targets and parameters as ``bench_retarget.py`` (all terms on). Prints the machine
load, then for the sequential ``solve_episode`` and the batched ``solve_episode_batched``: the 900-frame
solve time and the amortised ms/frame, for (a) a cold solve, (b) a re-solve with the same parameters warm
from the previous solution, (c) the GUI's re-solve after a slider change (warm from the solution of the
previous parameters); and how far the batched solution is from the sequential one (fingertips mm, joints
rad, per-frame total loss).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from bench_retarget import synthetic_inputs  # noqa: E402  (this folder is on sys.path when run as a script)


def best_of(k: int, fn):
    best, out = np.inf, None
    for _ in range(k):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=900)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs per figure")
    ap.add_argument("--pin", type=int, default=None, help="pin the process to this CPU")
    args = ap.parse_args()
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})

    from robopaint_studio.retarget.batch import solve_episode_batched
    from robopaint_studio.retarget.params import RetargetParams
    from robopaint_studio.retarget.solver import solve_episode

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs (wall clock, one thread)")
    n = args.frames
    params = RetargetParams(coupling_mode="soft", coupling=0.01)
    problem, inputs, fk, Q, T = synthetic_inputs(n, args.fps, params, key="bench-batch")
    slider = params.replace(lambda_dir=params.lambda_dir * 1.2, smoothness=params.smoothness * 1.5)
    print(f"\n{n} frames, all terms on; slider change: lambda_dir x1.2, smoothness x1.5")

    solve_episode(inputs, params, cache=None)  # warm-up
    t_seq, seq = best_of(args.repeat, lambda: solve_episode(inputs, params, cache=None))
    t_seq2, seq2 = best_of(args.repeat, lambda: solve_episode(inputs, slider, cache=None))
    t_cold, cold = best_of(args.repeat, lambda: solve_episode_batched(inputs, params))
    t_same, same = best_of(args.repeat, lambda: solve_episode_batched(inputs, params, warm=seq))
    t_sl, sl = best_of(args.repeat, lambda: solve_episode_batched(inputs, slider, warm=seq))

    def row(name: str, t: float, sol) -> None:
        print(f"  {name:<46s} {t:7.3f} s  {t / n * 1e3:6.3f} ms/frame  iterations/frame {sol.iterations.mean():5.2f}")

    print("  (budget: 900-frame re-solve <= 0.5 s)")
    row("sequential solve_episode", t_seq, seq)
    row("sequential solve_episode, slider params", t_seq2, seq2)
    row("batched, cold (sequential pass + sweeps)", t_cold, cold)
    row("batched, re-solve warm from same params", t_same, same)
    row("batched, slider re-solve warm from previous", t_sl, sl)

    def diff(a, b) -> str:
        oa = problem.kin.batch_forward(a.q, a.T_world_wrist)
        ob = problem.kin.batch_forward(b.q, b.T_world_wrist)
        tip = np.linalg.norm(oa["tip_pos"] - ob["tip_pos"], axis=-1) * 1e3
        dq = np.abs(a.q - b.q).max(axis=1)
        dl = b.losses["total"] - a.losses["total"]
        return (
            f"fingertips max {tip.max():.4f} mm (frames > 0.1 mm: {(tip.max(axis=1) > 0.1).sum()}),"
            f" joints max {dq.max():.2e} rad (frames > 1e-3: {(dq > 1e-3).sum()}),"
            f" total loss batched - sequential: sum {dl.sum():+.2e}, max {dl.max():+.2e}"
        )

    print("\naccuracy vs sequential (same params):")
    print("  cold:   " + diff(seq, cold))
    print("  same:   " + diff(seq, same))
    print("  slider: " + diff(seq2, sl))
    for name, s in (("sequential", seq), ("batched slider", sl), ("sequential slider", seq2)):
        o = problem.kin.batch_forward(s.q, s.T_world_wrist)
        e = np.linalg.norm(o["tip_pos"] - fk["tip_pos"], axis=-1) * 1e3
        print(f"  {name}: fingertip error vs truth mean {e.mean():.3f} mm; total loss {s.losses['total'].sum():.5f}")

    # both run to convergence: the sequential solver's default stop (1 % relative decrease) leaves a
    # path-dependent slack, so only converged solutions can be compared point by point
    import robopaint_studio.retarget.solver as solver_mod

    # (the synthetic glove wrist is the robot wrist less the default offset, so the prior agrees with the targets)
    rel = 1e-5
    slider0 = slider
    warm0 = solve_episode(inputs, params, cache=None)
    default_rel = solver_mod.REL_TOL
    solver_mod.REL_TOL = rel
    try:
        t_st, seq_t = best_of(1, lambda: solve_episode(inputs, slider0, cache=None))
    finally:
        solver_mod.REL_TOL = default_rel
    t_bt, bat_t = best_of(1, lambda: solve_episode_batched(inputs, slider0, warm=warm0, rel_tol=rel, sweep_tol=1e-6))
    print(f"\nconverged (relative tolerance {rel:g} in both), slider params:")
    row("sequential", t_st, seq_t)
    row("batched, warm from previous params", t_bt, bat_t)
    print("  batched vs sequential: " + diff(seq_t, bat_t))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
