"""Occlusion of the hand and the objects by the arm, and the robot base chosen from the views (issue 10).

    .venv/bin/python benchmarks/bench_occlusion.py                        # the bundled sample, RGB_Camera0
    .venv/bin/python benchmarks/bench_occlusion.py --view RGB_Camera0 --view RGB_Camera2 --episode EPISODE

The episode is retargeted as the export does (preset by object) and its right hand (else its only one)
replayed on the UR5 at the old default base (0.6 m behind the demonstration) and at the base
:func:`~robopaint_studio.render.base_choice.rank_robot_bases` chooses for the views. Prints the time of the
choice, of the occlusion pass per view and frame (two segmentation draws at ``--width`` px), and per view
the fraction of the hand's and the objects' pixels the arm hides (mean, share of frames over 5 %, max,
frames over ``--threshold``) at both bases, with the arm's reach.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from robopaint_studio.episode import estimate_table_pose, open_episode
from robopaint_studio.render.base_choice import rank_robot_bases
from robopaint_studio.render.episode_video import replay_on_robot
from robopaint_studio.render.occlusion import OcclusionReport, flag_frames, measure_occlusion
from robopaint_studio.render.views import episode_views, find_view
from robopaint_studio.review.sidecar import EpisodeSidecar


def _rows(label: str, report: OcclusionReport, threshold: float) -> None:
    flagged = len(flag_frames(report, threshold))
    for name in report.view_names:
        hand, obj = report.view(name)
        cells = []
        for what, x in (("hand", hand), ("objects", obj)):
            seen = x[np.isfinite(x)]
            if not len(seen):
                cells.append(f"{what} not in view")
                continue
            cells.append(f"{what} mean {seen.mean():6.1%}  >5% {np.mean(seen > 0.05):5.0%}  max {seen.max():6.1%}")
        print(f"  {label:<8} {name:<14} " + "   ".join(cells))
    print(f"  {label:<8} frames with more than {threshold:.0%} hidden in some view: {flagged}/{len(report.frames)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episode", type=Path, default=None, help="a DF-2 episode (default: the bundled sample)")
    ap.add_argument("--view", action="append", default=None, help="a view to score and measure (repeatable)")
    ap.add_argument("--width", type=int, default=160, help="occlusion render width (px)")
    ap.add_argument("--threshold", type=float, default=0.3)
    args = ap.parse_args()
    if args.episode is None:
        from robopaint_studio.cli import bundled_sample_path

        args.episode = bundled_sample_path()
    names = args.view or ["RGB_Camera0"]

    # the episode's own placement (if any) left out: the defaults are compared
    sidecar = dataclasses.replace(EpisodeSidecar.load(args.episode), T_world_robotbase=None)
    with open_episode(args.episode) as episode:
        views = [find_view(episode_views(episode, sidecar), n, label=str(args.episode)) for n in names]
        t0 = time.perf_counter()
        solution, old = replay_on_robot(episode, sidecar)
        print(f"{args.episode.name}: {episode.n_frames} frames, views {', '.join(names)}")
        print(f"retargeting + arm IK at the old base: {time.perf_counter() - t0:.2f} s")
        side = old.scene.hand_side

        t0 = time.perf_counter()
        old_report = measure_occlusion(old, views, max_width=args.width)
        dt = time.perf_counter() - t0
        n = len(views) * len(old_report.frames)
        print(f"occlusion pass: {1e3 * dt / n:.2f} ms per view and frame at {args.width} px "
              f"({dt:.2f} s for {len(old_report.frames)} frames x {len(views)} views, GL set-up included)")  # fmt: skip

        T_table = estimate_table_pose(episode)
        t0 = time.perf_counter()
        ranked = rank_robot_bases(episode, side, T_table, views, hand=solution[side])
        dt = time.perf_counter() - t0
        best = ranked[0]
        print(f"choice: {dt:.2f} s ({len(ranked)} candidates screened, {sum(c.verified for c in ranked)} verified "
              f"on the full replay)")  # fmt: skip
        new = best.playback
        assert new is not None
        new_report = measure_occlusion(new, views, max_width=args.width)

        for label, pb, report in (("old", old, old_report), ("chosen", new, new_report)):
            p = pb.scene.T_world_robotbase[:3, 3]
            print(f"{label} base at ({p[0]:+.3f}, {p[1]:+.3f}, {p[2]:+.3f}) m, "
                  f"reachable {pb.arm.reachable.mean():.1%} of frames")  # fmt: skip
            _rows(label, report, args.threshold)
        full = measure_occlusion(old, views[:1], stride=5, max_width=None)
        low = old_report.view(views[0].name)[0][::5]
        print(f"resolution check (old base, {views[0].name}, every 5th frame): hand hidden mean "
              f"{np.nanmean(full.hand_hidden[0]):.1%} at {views[0].width} px vs {np.nanmean(low):.1%} at "
              f"{args.width} px")  # fmt: skip


if __name__ == "__main__":
    main()
