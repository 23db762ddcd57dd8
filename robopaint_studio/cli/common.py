"""What every command shares: the usage error, the ``--state-dir`` option and the bundled samples."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import RobopaintError
from ..paths import cache_dir

if TYPE_CHECKING:
    from ..review.state import StateDir

__all__ = [
    "BUNDLED_SAMPLE_SEED",
    "AddCommand",
    "UsageError",
    "add_state_dir",
    "bundled_sample_path",
    "full_sample_path",
    "state_for",
]

BUNDLED_SAMPLE_SEED = 0

#: ``add_parser`` of the top-level parser's subcommands: ``add_command("render", help=...)`` -> its parser.
AddCommand = Callable[..., argparse.ArgumentParser]


class UsageError(RobopaintError):
    """Bad input on the command line (a one-line message; exit code 2, nothing written)."""


def _cached_sample(name: str, what: str, **options: Any) -> Path:
    """A sample episode ``name`` in the user cache, generated with ``SampleOptions(**options)`` on first use."""
    from ..sample.generate import SampleOptions, generate_sample

    path = cache_dir("samples") / name
    if not path.exists():
        print(f"Preparing {what} in {path} (first run only) ...", file=sys.stderr)
        generate_sample(path, SampleOptions(**options), progress=lambda m: print(m, file=sys.stderr))
    return path


def bundled_sample_path() -> Path:
    """The bundled sample episode, generated into the user cache on first use."""
    name = f"episode_000000_{BUNDLED_SAMPLE_SEED:06d}_R3_S01_glove.hdf5"
    return _cached_sample(name, "the bundled sample episode", seed=BUNDLED_SAMPLE_SEED)


def full_sample_path() -> Path:
    """The near-real-size ``--full`` sample (30 s) the benchmarks run on, generated into the user cache on
    first use (which takes long)."""
    return _cached_sample("bench_full_glove.hdf5", "a --full sample", seed=0, full=True, workers=os.cpu_count() or 1)


def state_for(path: Path, state_dir: Path | None) -> StateDir | None:
    """The :class:`~..review.state.StateDir` of ``--state-dir`` for ``path`` (created and bound to its data
    folder), None without one (the state is then in the data folder)."""
    if state_dir is None:
        return None
    from ..review.state import StateDir, StateDirError

    state = StateDir.locate(path, state_dir)
    try:
        state.prepare()
    except StateDirError as exc:
        raise UsageError(str(exc)) from None
    return state


def add_state_dir(p: argparse.ArgumentParser) -> None:
    """The ``--state-dir DIR`` option of serve, export, render and log."""
    p.add_argument("--state-dir", type=Path, default=None, metavar="DIR",
                   help="keep the review store, the sidecars and the GUI's outputs in DIR instead of the data folder "
                        "(which is then only read: for data on a read-only mount); one DIR per data folder")


def add_background(p: argparse.ArgumentParser) -> None:
    """The ``--background`` choice of export and batch: what the dataset's views are painted over."""
    from ..render.background_choice import BACKGROUNDS

    p.add_argument("--background", choices=BACKGROUNDS, default="auto",
                   help="what the views are painted over: auto (default: virtual views over the room's splat "
                        "scene where there is one, else the RGB-D static scene; cameras over their clean plate), "
                        "clean_plate, rgbd, or splat (the splat_scene.json found up from each episode)")
