"""``sample``, ``inspect`` and ``check``: write a synthetic episode, summarise one, list a folder's anomalies."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from .common import AddCommand, UsageError

__all__ = ["cmd_check", "cmd_inspect", "cmd_sample", "register"]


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


def cmd_check(args: argparse.Namespace) -> int:
    """Every episode of a folder (or one file) with its anomalies; exit 1 when any would be refused by an export."""
    from ..episode.catalog import scan_folder
    from ..episode.inspect import BAD_FRAME_KINDS, blocks_export, episode_anomalies
    from ..episode.reader import open_episode

    src = Path(args.path).resolve()
    if not src.exists():
        raise UsageError(f"{args.path}: no such episode or folder")
    folder = src if src.is_dir() else src.parent
    entries = [e for e in scan_folder(folder) if src.is_dir() or e.path == src.name]
    refused = 0
    for entry in entries:
        if not entry.ok:
            print(f"UNREADABLE  {entry.path}: {entry.error}")
            refused += 1
            continue
        with open_episode(folder / entry.path) as episode:
            anomalies = episode_anomalies(episode, check_video=not args.no_video)
        blocking = [a for a in anomalies if blocks_export(a)]
        frames = [a for a in anomalies if a.kind in BAD_FRAME_KINDS]
        refused += bool(blocking or frames)
        verdict = "REFUSED" if blocking or frames else "ok"
        print(f"{verdict:>10}  {entry.path}: {len(anomalies)} anomalies"
              + (f", {len(blocking)} keep it out of an export (--accept-anomalies)" if blocking else "")
              + (f", {len(frames)} with bad frames (--skip-bad-frames drops them)" if frames else ""))  # fmt: skip
        for a in anomalies:
            tag = "BLOCKS " if blocks_export(a) else "BAD FRAMES " if a.kind in BAD_FRAME_KINDS else ""
            print(f"            {tag}{a}")
    print(f"{len(entries)} file(s): {len(entries) - refused} can be exported, {refused} cannot")
    return 1 if refused else 0


def register(add_command: AddCommand) -> None:
    """The ``sample``, ``inspect`` and ``check`` subcommands."""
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

    p = add_command("check", help="list every episode's anomalies; exit 1 when an export would refuse one")
    p.add_argument("path", type=Path, help="a folder of episodes (searched recursively) or one episode")
    p.add_argument("--no-video", action="store_true", help="skip indexing the video payloads")
    p.set_defaults(func=cmd_check)
