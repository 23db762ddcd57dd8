"""``render``: the robot painted into cameras or virtual views of an episode, to MP4."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import AddCommand, UsageError, add_state_dir, state_for
from .progress import ProgressBar

__all__ = ["cmd_render", "register"]


def cmd_render(args: argparse.Namespace) -> int:
    from ..render.background_choice import BACKGROUNDS, BackgroundChoice, check_background
    from ..render.episode_video import render_episode_video

    if args.out.suffix.lower() != ".mp4":
        raise UsageError(f"{args.out}: the output must be an .mp4 file")
    frames = None
    if args.frames:
        try:
            a, _, b = args.frames.partition(":")
            frames = slice(int(a) if a else None, int(b) if b else None)
        except ValueError:
            raise UsageError(f"--frames {args.frames!r}: expected START:STOP (frame indices)") from None
    # --background names what the views are painted over, or an image drawn behind them all (a swap)
    choice: BackgroundChoice = "auto"
    image: Path | None = None
    if args.background in BACKGROUNDS:
        choice = check_background(args.background)
    elif args.background is not None:
        image = Path(args.background)
    colors = {}
    for item in args.object_color or ():
        name, _, value = item.partition("=")
        try:
            rgb = tuple(float(v) for v in value.split(","))
        except ValueError:
            rgb = ()
        if not name or len(rgb) != 3 or not all(0.0 <= v <= 1.0 for v in rgb):
            raise UsageError(f"--object-color {item!r}: expected NAME=R,G,B with values in 0..1")
        colors[name] = rgb
    with ProgressBar() as bar:
        try:
            out = render_episode_video(args.episode, args.out, views=args.view, preset=args.preset, arm=args.arm,
                                       max_width=args.max_width, frames=frames, background=image,
                                       background_choice=choice,
                                       object_colors=colors, progress=bar,
                                       state=state_for(args.episode, args.state_dir))  # fmt: skip
        except (KeyError, ValueError) as exc:
            raise UsageError(str(exc.args[0]) if exc.args else str(exc)) from None
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB)")
    return 0


def register(add_command: AddCommand) -> None:
    """The ``render`` subcommand."""
    p = add_command("render", help="paint the robot into views of an episode and write an MP4")
    p.add_argument("episode", type=Path)
    p.add_argument("--view", action="append", required=True,
                   help="a camera (e.g. RGB_Camera0) or a virtual view of the episode's sidecar; repeat for more")
    p.add_argument("-o", "--out", type=Path, required=True, help="the .mp4 to write (views side by side)")
    p.add_argument("--preset", default=None, help="retargeting preset (default: by the episode's object)")
    p.add_argument("--arm", default="ur5", help="arm name (ur5, panda) or an arm URDF path")
    p.add_argument("--max-width", type=int, default=640, help="width of each view's tile (px) at most")
    p.add_argument("--frames", default=None, help="START:STOP observation frames (default: all)")
    p.add_argument("--background", default=None, metavar="auto|clean_plate|rgbd|splat|IMAGE",
                   help="what the views are painted over: auto (default: virtual views over the room's splat "
                        "scene where there is one, else the RGB-D static scene; cameras over their clean plate), "
                        "clean_plate, rgbd, splat (the splat_scene.json found up from the episode), or an image "
                        "behind every view (e.g. another scene's)")
    p.add_argument("--object-color", action="append", metavar="NAME=R,G,B",
                   help="recolour an object (values 0..1); repeatable")
    add_state_dir(p)
    p.set_defaults(func=cmd_render)
