"""``log``: an episode to Rerun (an ``.rrd`` file and/or a spawned viewer)."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path
from typing import TYPE_CHECKING

from .common import AddCommand, UsageError, add_state_dir, state_for
from .progress import ProgressBar

if TYPE_CHECKING:
    from ..episode.reader import Episode
    from ..logging import SolutionArg
    from ..render.playback import RobotPlayback
    from ..render.preview import Painter

__all__ = ["VIDEO_CHOICES", "VIDEO_HELP", "cmd_log", "register"]

#: ``--video``: the choices and their cost, said here (not imported: ``robopaint_studio.logging`` loads Rerun,
#: and ``--help`` stays quick); the default is :data:`robopaint_studio.logging.DEFAULT_VIDEO_MODE`'s, why there.
#: Figures: ``benchmarks/bench_rerun_log.py --video copy,av1,h264``.
VIDEO_CHOICES = ("av1", "h264", "copy")
VIDEO_HELP = (
    "how camera videos go into the recording. av1 (default): re-encoded to AV1, plays in the web viewer "
    "(Chromium has no HEVC decoder) and in the native viewer without ffmpeg, about the size of the HEVC "
    "source; h264: re-encoded to H.264, plays in every web viewer, several times larger than av1; copy: the "
    "payloads as they are, fastest, but HEVC cameras show decode errors where the viewer has no HEVC decoder. "
    "Cost on 2 cores: the 5 s sample's 9 cameras take 0.5 s (copy), 2.4 s (av1), 0.8 s (h264); a 5 s episode "
    "of the full rig (14 cameras, 11 at 1920x1200) 2.6 s / 18 MB (copy), 30 s / 16 MB (av1), 17 s / 34 MB "
    "(h264): the 30 s episode takes ~15 s with copy, ~3 min with av1"
)


def cmd_log(args: argparse.Namespace) -> int:
    from ..logging import log_episode

    if args.out is None and not args.spawn:
        raise UsageError("give -o OUT.rrd, --spawn, or both")
    if args.out is not None and args.out.suffix != ".rrd":
        raise UsageError(f"{args.out}: the output must be a .rrd file")
    solution: SolutionArg = "solve" if args.retarget else None
    robot: RobotPlayback | None = None
    painters: list[tuple[str, Painter]] = []
    episode: Path | Episode = args.episode
    with ProgressBar() as bar, contextlib.ExitStack() as stack:
        if args.robot or args.paint:
            from ..episode import open_episode
            from ..render.episode_video import replay_on_robot
            from ..render.preview import Painter
            from ..render.views import episode_views, find_view
            from ..review.sidecar import EpisodeSidecar

            episode = stack.enter_context(open_episode(args.episode))
            sidecar = EpisodeSidecar.load(args.episode, state=state_for(args.episode, args.state_dir))
            # the base chosen for the painted cameras, so the arm does not hide the hand in them
            every = episode_views(episode, sidecar)
            try:
                views = [find_view(every, name, label=str(args.episode)) for name in args.paint or ()]
            except KeyError as exc:
                raise UsageError(str(exc.args[0]) if exc.args else str(exc)) from None
            solution, robot = replay_on_robot(episode, sidecar, progress=bar, views=views)
            for name in args.paint or ():
                painter = Painter(episode, robot, max_width=640)
                stack.callback(painter.close)
                painters.append((name, painter))
        out = log_episode(episode, args.out, spawn=args.spawn, solution=solution, robot=robot, painted=painters,
                          overlays=not args.no_overlays, progress=lambda d, n: bar("logging", d, n),
                          video=args.video,
                          video_progress=lambda cam, d, n: bar(f"{args.video} {cam}", d, n))  # fmt: skip
    if out is not None:
        print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB)")
    return 0


def register(add_command: AddCommand) -> None:
    """The ``log`` subcommand."""
    p = add_command("log", help="log an episode to Rerun (.rrd file and/or a spawned viewer)")
    p.add_argument("episode", type=Path)
    p.add_argument("-o", "--out", type=Path, default=None, help="the .rrd file to write")
    p.add_argument("--spawn", action="store_true", help="stream to a Rerun viewer started for it")
    p.add_argument("--retarget", action="store_true", help="also solve and log the DexH13 and its losses")
    p.add_argument("--no-overlays", action="store_true", help="skip the 2D overlays on the camera images")
    p.add_argument("--robot", action="store_true", help="also replay the hand on the arm (retargeting + arm IK)")
    p.add_argument("--paint", action="append", metavar="CAMERA", help="also log the robot painted into CAMERA")
    p.add_argument("--video", choices=VIDEO_CHOICES, default=VIDEO_CHOICES[0], help=VIDEO_HELP)
    add_state_dir(p)
    p.set_defaults(func=cmd_log)
