"""``robopaint-studio``: the command line.

    robopaint-studio                      serve the bundled sample episode in the browser
    robopaint-studio serve [EPISODE | FOLDER] [--host 127.0.0.1] [--port 8080] [--allow-remote] [--allow-origin URL]
                                          the review workstation (viser) on a folder of episodes
    robopaint-studio sample OUT.hdf5      write a synthetic DF-2 episode
    robopaint-studio inspect EPISODE      summarise an episode and list its anomalies
    robopaint-studio check PATH [--status STATUS ...] [-o REPORT_DIR] [--workers N] [--skip-unchanged]
                     [--anomalies-only]
                                          triage: anomalies, retargeting, arm reach, physics, quality flags, a
                                          report (HTML, CSV, JSON) and the numbers in the review store
    robopaint-studio render EPISODE --view NAME [--view NAME ...] -o OUT.mp4
                                          the robot painted into cameras or virtual views, to MP4
    robopaint-studio export PATH -o OUT --format lerobot|df2r|both [--status approved|any] [--view NAME ...]
                     [--fps 30] [--size 224] [--fit pad|crop|stretch] [--lerobot-version 3.0|2.1] [--link-cameras]
                     [--params approved|preset] [--skip-bad-frames] [--accept-anomalies] [--overwrite] [--dry-run]
                                          reviewed episodes to a LeRobot dataset and/or DF-2R files
    robopaint-studio log EPISODE -o OUT.rrd [--spawn] [--retarget]
                                          log the episode to Rerun
    robopaint-studio retarget EPISODE -o OUT_dh13.hdf5 [--preset NAME] [--set key=value ...]
                     [--hand-urdf PATH] [--glove-urdf PATH] [--link-cameras]
                                          retarget both hands to the DexH13 and write DF-2R
    robopaint-studio batch PATH -o OUT [--steps check,retarget,export] [--format lerobot|df2r|both]
                     [--status approved|any] [--address auto|HOST:PORT] [--workers N] [--dashboard]
                                          a whole collection with Ray (one task per episode), on this machine or
                                          a cluster: resumable, one packed LeRobot v3.0 dataset, a run report
    robopaint-studio align-splat SPLAT.ply --episode EPISODE [--marker-size-mm 100] [--dictionary 4X4_50] [-o FOLDER]
                                          align a room's Gaussian splat to the world by ArUco markers seen by the
                                          episode's cameras; writes splat_scene.json (used by every episode below)

serve, check, export, render and log take ``--state-dir DIR``: the review store, the sidecars and the GUI's outputs
are kept in DIR instead of the data folder (which is then only read; a read-only folder served without it is
shown read-only).

Errors about the user's data are one line naming the file, the HDF5 path and what was expected; the exit
code is non-zero. Progress goes to stderr: a bar per stage on a terminal, one plain line per stage elsewhere.

One module per command group (:mod:`.episodes`: sample, inspect; :mod:`.check`; :mod:`.serve`; :mod:`.render`;
:mod:`.export`; :mod:`.log`; :mod:`.retarget`; :mod:`.batch`; :mod:`.splat`), each with its ``cmd_*`` functions and a
``register`` that adds its subcommands; :mod:`.common` holds what they share, :mod:`.progress` the progress bar.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ..errors import RobopaintError
from . import batch, check, episodes, export, log, render, retarget, serve, splat
from .common import BUNDLED_SAMPLE_SEED, UsageError, bundled_sample_path, full_sample_path
from .progress import ProgressBar
from .serve import limit_malloc_arenas

__all__ = [
    "BUNDLED_SAMPLE_SEED",
    "ProgressBar",
    "UsageError",
    "build_parser",
    "bundled_sample_path",
    "full_sample_path",
    "limit_malloc_arenas",
    "main",
]


def build_parser() -> argparse.ArgumentParser:
    """The ``robopaint-studio`` parser: every subcommand, each set to run its ``cmd_*`` function."""
    parser = argparse.ArgumentParser(prog="robopaint-studio", description=__doc__.split("\n\n")[0])
    parser.set_defaults(func=serve.cmd_default)
    sub = parser.add_subparsers(dest="command")
    episodes.register(sub.add_parser)  # sample, inspect
    check.register(sub.add_parser)
    serve.register(sub.add_parser)
    render.register(sub.add_parser)
    export.register(sub.add_parser)
    log.register(sub.add_parser)
    retarget.register(sub.add_parser)
    batch.register(sub.add_parser)
    splat.register(sub.add_parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except RobopaintError as exc:
        # bad input or a bad request (any of the package's errors): one line naming the file (and HDF5 path)
        # and what was expected
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
