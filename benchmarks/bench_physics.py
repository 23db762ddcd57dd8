"""The physics check (issue 13): replay time on one core, and the sample's verdict with the default parameters
and with its preset.

    python benchmarks/bench_physics.py [EPISODE] [--duration S] [--repeat N] [--pin CPU]

Without EPISODE a sample of ``--duration`` seconds (default 30 s = 900 frames; seed 0) is generated into a
temporary folder first (not timed). Prints, for the "default" preset and for the episode's own preset: the
retargeting time (not part of the budget), the physics check's time (scene build + replay + measures; median
and best of ``--repeat``), MuJoCo steps per second, the verdict, the contact error, deviation and penetration,
and the process's peak memory. Budget: a 900-frame replay <= 2 s on one core.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("episode", nargs="?", type=Path, help="a DF-2 episode (default: generate a sample)")
    ap.add_argument("--duration", type=float, default=30.0, help="seconds of the generated sample")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pin", type=int, default=None, help="pin the process to this CPU")
    args = ap.parse_args()
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})

    from robopaint_studio.episode import open_episode
    from robopaint_studio.physics import check_physics
    from robopaint_studio.retarget import preset_for_object, resolve_params, retarget_episode

    with tempfile.TemporaryDirectory(prefix="bench_physics_") as tmp:
        src = args.episode
        if src is None:
            from robopaint_studio.sample.generate import SampleOptions, generate_sample

            print(f"generating a {args.duration:.0f} s sample ...", flush=True)
            src = generate_sample(Path(tmp) / "episode_000000_000000_R3_S01_glove.hdf5",
                                  SampleOptions(seed=0, duration_s=args.duration))  # fmt: skip
        with open_episode(src) as episode:
            own = preset_for_object([o.name for o in episode.objects])
            print(f"{src.name}: {episode.n_frames} frames at {episode.fps:.0f} Hz; presets: default, {own}")
            for preset in dict.fromkeys(["default", own]):
                params, _ = resolve_params([], preset=preset)
                t0 = time.perf_counter()
                result = retarget_episode(episode, params=params, preset=preset)
                t_retarget = time.perf_counter() - t0
                times, check = [], None
                for _ in range(args.repeat):
                    t0 = time.perf_counter()
                    check = check_physics(episode, result)
                    times.append(time.perf_counter() - t0)
                assert check is not None
                s = check.summary()
                print(f"\npreset {preset!r} (retargeting {t_retarget:.2f} s, not timed below)")
                print(f"  physics check: median {statistics.median(times):.3f} s, best {min(times):.3f} s "
                      f"over {args.repeat} runs ({episode.n_frames} frames; budget 2 s for 900)")
                print(f"  verdict: {'SUCCESS' if check.success else 'FAILED: ' + check.reason}")
                print(f"  contact error (the paper's way) {s['sim_contact_error_mean_mm']:.2f} mm over "
                      f"{s['glove_contact_frames']} glove-contact frames; pad agreement "
                      f"{s['pad_contact_agreement']:.0%}")
                print(f"  object deviation mean {s['object_pos_dev_mean_mm']:.1f} mm, max {s['object_pos_dev_max_mm']:.1f}"
                      f" mm, final {s['object_final_pos_dev_mm']:.1f} mm, rotation max {s['object_rot_dev_max_deg']:.1f}"
                      f" deg")
                print(f"  penetration max {s['sim_penetration_max_mm']:.2f} mm, mean {s['sim_penetration_mean_mm']:.2f}"
                      " mm (frames with contact)")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\npeak memory {rss:.0f} MB (this process: episode reads, retargeting and the simulation)")
    print("paper (RoboPaint, real objects, 10 objects x 10 demos): contact error 3.86 mm, success 84 %; ours is")
    print("simulated on a synthetic episode with our own DexH13 model: not comparable as evidence, only as scale")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
