"""``retarget``: both hands of an episode to the DexH13, written as DF-2R."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import TYPE_CHECKING

from .common import AddCommand, UsageError
from .progress import ProgressBar

if TYPE_CHECKING:
    from ..episode.reader import Episode
    from ..retarget import RetargetResult

__all__ = ["cmd_retarget", "register"]


def cmd_retarget(args: argparse.Namespace) -> int:
    from ..episode.reader import open_episode
    from ..export.outputs import OutputError, check_folder, check_space, estimate_df2r_bytes, write_df2r_isolated
    from ..retarget import RetargetInputError, resolve_params, retarget_episode

    src, out = Path(args.episode), Path(args.out)
    try:
        same = src.exists() and out.exists() and os.path.samefile(src, out)
    except OSError:
        same = False
    if same or src.resolve() == out.resolve():
        raise UsageError(f"{out}: the output would overwrite the input episode; choose another -o")
    if out.suffix not in (".hdf5", ".h5"):
        raise UsageError(f"{out}: the output should be an .hdf5 file (e.g. …_dh13.hdf5)")
    if out.is_dir():
        raise UsageError(f"{out}: a folder is in the way (expected the DF-2R file, or nothing)")
    for label, paths in (("--hand-urdf", args.hand_urdf), ("--glove-urdf", args.glove_urdf)):
        for path in paths or ():
            if not Path(path).is_file():
                raise UsageError(f"{label} {path}: no such file")
    with open_episode(src) as episode, ProgressBar() as bar:
        try:
            params, preset = resolve_params([o.name for o in episode.objects], preset=args.preset,
                                            overrides=args.set or [])
        except RetargetInputError as exc:
            raise UsageError(str(exc)) from None
        try:
            # the output's folder and room for the file, before minutes of solving
            check_folder(out.parent, "DF-2R file")
            check_space(out, estimate_df2r_bytes(episode, link_cameras=args.link_cameras), "DF-2R file")
            result = retarget_episode(episode, params=params, preset=preset, hand_urdf=args.hand_urdf,
                                      glove_urdf=args.glove_urdf, progress=bar)
            physics_line = _physics(episode, result, bar) if args.physics else "physics check: not run (--no-physics)"
            # in a child process: HDF5 cannot close a file it failed to write (disk full) without crashing
            write_df2r_isolated(result, episode, out, link_cameras=args.link_cameras, progress=bar)
        except (RetargetInputError, OutputError) as exc:
            raise UsageError(str(exc)) from None
    for line in result.summary_lines():
        print(line)
    print(physics_line)
    for note in result.notes + [f"{s} hand: {n}" for s, h in result.hands.items() for n in h.notes]:
        print(f"note: {note}")
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB)")
    return 0


def _physics(episode: Episode, result: RetargetResult, bar: ProgressBar) -> str:
    """Run the physics check and put its numbers into the DF-2R metrics; its line for people."""
    from ..physics import PhysicsInputError, attach_physics, check_physics

    try:
        check = check_physics(episode, result, progress=lambda done, total: bar("physics check", done, total))
    except PhysicsInputError as exc:
        return f"physics check: not run: {exc}"
    attach_physics(result, check)
    return check.summary_line()


def register(add_command: AddCommand) -> None:
    """The ``retarget`` subcommand."""
    p = add_command("retarget", help="retarget an episode's hands to the DexH13 and write DF-2R")
    p.add_argument("episode", type=Path, help="a DF-2 episode (*_glove.hdf5)")
    p.add_argument("-o", "--out", type=Path, required=True, help="the DF-2R file to write (*_dh13.hdf5)")
    p.add_argument("--preset", default=None,
                   help="parameter preset (default: the one named like the episode's object, else 'default')")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override one parameter (repeatable)")
    p.add_argument("--hand-urdf", type=Path, action="append", default=None,
                   help="another DexH13 URDF (e.g. the vendor's); repeat for both hands: each serves the hand it "
                        "describes, the other keeps ours")
    p.add_argument("--glove-urdf", type=Path, action="append", default=None,
                   help="another glove URDF (repeatable, as --hand-urdf)")
    p.add_argument("--link-cameras", action="store_true",
                   help="store the cameras as HDF5 external links to the input instead of copying them")
    p.add_argument("--no-physics", dest="physics", action="store_false",
                   help="skip the physics check (MuJoCo replay with the object; about 1 s per 5 s of episode) whose "
                        "numbers otherwise go into the DF-2R metrics")
    p.set_defaults(func=cmd_retarget)
