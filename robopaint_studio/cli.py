"""``robopaint-studio``: the command line.

    robopaint-studio                      prepare the bundled sample episode and open it
    robopaint-studio sample OUT.hdf5      write a synthetic DF-2 episode
    robopaint-studio inspect EPISODE      summarise an episode and list its anomalies

Errors about the user's data are one line naming the file, the HDF5 path and what was expected; the exit
code is non-zero.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from .episode.errors import EpisodeError
from .paths import cache_dir

BUNDLED_SAMPLE_SEED = 0


def bundled_sample_path() -> Path:
    """The bundled sample episode, generated into the user cache on first use."""
    from .sample.generate import SampleOptions, generate_sample

    path = cache_dir("samples") / f"episode_000000_{BUNDLED_SAMPLE_SEED:06d}_R3_S01_glove.hdf5"
    if not path.exists():
        print(f"Preparing the bundled sample episode in {path} (first run only) ...", file=sys.stderr)
        generate_sample(path, SampleOptions(seed=BUNDLED_SAMPLE_SEED), progress=lambda m: print(m, file=sys.stderr))
    return path


def _cmd_sample(args: argparse.Namespace) -> int:
    from .sample.generate import SampleOptions, generate_sample

    options = SampleOptions(seed=args.seed, full=args.full, duration_s=args.duration,
                            extrinsics_convention=args.extrinsics_convention, gop=args.gop,
                            workers=args.workers or (os.cpu_count() or 1 if args.full else 1))
    generate_sample(args.out, options, progress=print)
    return 0


def _cmd_inspect(args: argparse.Namespace) -> int:
    from .episode.inspect import format_report, inspect_episode
    from .episode.reader import open_episode

    with open_episode(args.episode, extrinsics=args.extrinsics, depth_unit=args.depth_unit) as episode:
        print(format_report(inspect_episode(episode, check_video=not args.no_video)))
    return 0


def _cmd_default(args: argparse.Namespace) -> int:
    args.episode = bundled_sample_path()
    args.extrinsics, args.depth_unit, args.no_video = "auto", "mm", False
    return _cmd_inspect(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="robopaint-studio", description=__doc__.split("\n\n")[0])
    parser.set_defaults(func=_cmd_default)
    sub = parser.add_subparsers(dest="command")

    p = sub.add_parser("sample", help="write a synthetic DF-2 sample episode")
    p.add_argument("out", type=Path)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--full", action="store_true", help="near real size: 11 RGB 1920x1200, 3 RGB-D 1280x720, 30 s")
    p.add_argument("--duration", type=float, default=None, help="seconds (default 5, or 30 with --full)")
    p.add_argument("--extrinsics-convention", choices=["T_world_cam", "T_cam_world"], default="T_world_cam",
                   help="direction in which camera extrinsics are stored")
    p.add_argument("--gop", type=int, default=250, help="keyframe interval of the encoded videos")
    p.add_argument("--workers", type=int, default=None, help="render processes (default: all cores with --full)")
    p.set_defaults(func=_cmd_sample)

    p = sub.add_parser("inspect", help="summarise an episode and list anomalies")
    p.add_argument("episode", type=Path)
    p.add_argument("--extrinsics", choices=["auto", "T_world_cam", "T_cam_world"], default="auto")
    p.add_argument("--depth-unit", choices=["mm", "m", "0.1mm"], default="mm")
    p.add_argument("--no-video", action="store_true", help="skip indexing the video payloads")
    p.set_defaults(func=_cmd_inspect)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except EpisodeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
