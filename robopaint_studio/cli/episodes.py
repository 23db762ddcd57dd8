"""``sample`` and ``inspect``: write a synthetic episode, summarise one."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from .common import AddCommand

__all__ = ["cmd_inspect", "cmd_sample", "register"]


def cmd_sample(args: argparse.Namespace) -> int:
    from ..sample.generate import SampleOptions, generate_sample

    options = SampleOptions(seed=args.seed, full=args.full, duration_s=args.duration,
                            extrinsics_convention=args.extrinsics_convention, gop=args.gop,
                            workers=args.workers or (os.cpu_count() or 1 if args.full else 1))
    generate_sample(args.out, options, progress=print)
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    from ..episode.inspect import format_report, inspect_episode
    from ..episode.reader import open_episode

    with open_episode(args.episode, extrinsics=args.extrinsics, depth_unit=args.depth_unit) as episode:
        print(format_report(inspect_episode(episode, check_video=not args.no_video)))
    return 0


def register(add_command: AddCommand) -> None:
    """The ``sample`` and ``inspect`` subcommands."""
    p = add_command("sample", help="write a synthetic DF-2 sample episode")
    p.add_argument("out", type=Path)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--full", action="store_true", help="near real size: 11 RGB 1920x1200, 3 RGB-D 1280x720, 30 s")
    p.add_argument("--duration", type=float, default=None, help="seconds (default 5, or 30 with --full)")
    p.add_argument("--extrinsics-convention", choices=["T_world_cam", "T_cam_world"], default="T_world_cam",
                   help="direction in which camera extrinsics are stored")
    p.add_argument("--gop", type=int, default=250, help="keyframe interval of the encoded videos")
    p.add_argument("--workers", type=int, default=None, help="render processes (default: all cores with --full)")
    p.set_defaults(func=cmd_sample)

    p = add_command("inspect", help="summarise an episode and list anomalies")
    p.add_argument("episode", type=Path)
    p.add_argument("--extrinsics", choices=["auto", "T_world_cam", "T_cam_world"], default="auto")
    p.add_argument("--depth-unit", choices=["mm", "m", "0.1mm"], default="mm")
    p.add_argument("--no-video", action="store_true", help="skip indexing the video payloads")
    p.set_defaults(func=cmd_inspect)
