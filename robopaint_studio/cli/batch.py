"""``batch``: a whole collection checked, retargeted and exported with Ray, on this machine or a cluster."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, TextIO

from tqdm import tqdm

from .common import AddCommand, UsageError, add_background, add_state_dir, state_for
from .progress import is_terminal

if TYPE_CHECKING:
    from ..batch import BatchCounts, EpisodeOutcome

__all__ = ["BatchBar", "cmd_batch", "register"]


class BatchBar:
    """The batch's one progress bar: episodes finished of all, with done / failed / running, frames/s and the ETA
    (tqdm's) on a terminal; elsewhere one plain line per finished episode."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self._bar: tqdm | None = None
        self._finished = -1

    def __call__(self, counts: BatchCounts) -> None:
        fps = counts.frames / counts.seconds if counts.seconds > 0 else 0.0
        status = f"done {counts.done}, failed {counts.failed}, running {counts.running}, {fps:.0f} frames/s"
        if is_terminal(self.stream):
            if self._bar is None:
                self._bar = tqdm(total=counts.total, desc="batch", unit="episode", file=self.stream,
                                 dynamic_ncols=True)  # fmt: skip
            self._bar.total = counts.total
            self._bar.update(counts.finished - self._bar.n)
            self._bar.set_postfix_str(status, refresh=True)
        elif counts.finished != self._finished:
            per_min = 60.0 * counts.finished / counts.seconds if counts.seconds > 0 else 0.0
            left = counts.total - counts.finished
            eta = f", ETA {left / per_min:.1f} min" if per_min > 0 and left else ""
            self.stream.write(f"batch: {counts.finished}/{counts.total} ({status}, {per_min:.1f} episodes/min{eta})\n")
            self.stream.flush()
        self._finished = counts.finished

    def item(self, line: str) -> None:
        """A finished episode's line, above the bar."""
        if self._bar is not None:
            self._bar.write(line, file=self.stream)

    def __enter__(self) -> BatchBar:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if self._bar is not None:
            self._bar.close()


def _describe(outcome: EpisodeOutcome) -> str:
    if not outcome.ok:
        return f"   FAILED  {outcome.episode}: {(outcome.error or '').splitlines()[0] if outcome.error else ''}"
    tries = f", {outcome.attempts} tries" if outcome.attempts > 1 else ""
    return f"     done  {outcome.episode} ({outcome.frames} frames, {outcome.seconds:.1f} s{tries})"


def cmd_batch(args: argparse.Namespace) -> int:
    from ..batch import BatchError, run_batch
    from ..batch.manifest import BatchManifestError

    if not args.path.exists():
        raise UsageError(f"{args.path}: no such episode or folder")
    steps = tuple(s.strip() for s in args.steps.split(",") if s.strip())
    t0 = time.perf_counter()
    with BatchBar() as bar:
        try:
            report = run_batch(path=args.path, out=args.out, steps=steps, format=args.format, status=args.status,
                               address=args.address, workers=args.workers, dashboard=args.dashboard,
                               views=args.view or (), view_tasks=args.view_tasks, size=args.size, fit=args.fit,
                               background=args.background,
                               state=state_for(args.path, args.state_dir), progress=bar,
                               on_result=lambda o: bar.item(_describe(o)),
                               data_files_size_in_mb=args.data_files_size_in_mb,
                               video_files_size_in_mb=args.video_files_size_in_mb)  # fmt: skip
        except (BatchError, BatchManifestError) as exc:
            raise UsageError(str(exc)) from None
    if report.cluster.get("dashboard"):
        print(f"Ray dashboard: {report.cluster['dashboard']}")
    print(report.summary())
    print(f"({time.perf_counter() - t0:.1f} s in all, Ray start and pack included)")
    return 1 if report.failed else 0


def register(add_command: AddCommand) -> None:
    """The ``batch`` subcommand."""
    p = add_command("batch", help="check, retarget and export a whole collection with Ray (this machine or a cluster)")
    p.add_argument("path", type=Path, help="a folder of episodes (on a cluster: a path every node sees)")
    p.add_argument("-o", "--out", type=Path, required=True,
                   help="output folder: lerobot/, df2r/, batch_report.json (on a cluster: a shared path)")
    p.add_argument("--steps", default="check,retarget,export",
                   help="comma-separated, of check (triage into the review store), retarget (with the approved "
                        "parameters; without export: DF-2R files), export (--format, from that retargeting); "
                        "default: all three")  # fmt: skip
    p.add_argument("--format", choices=["lerobot", "df2r", "both"], default="lerobot")
    p.add_argument("--status", choices=["approved", "any"], default="approved",
                   help="which episodes, by review status (default: approved)")
    p.add_argument("--address", default=None, metavar="auto|HOST:PORT",
                   help="join this Ray cluster (auto: the one `ray start` made here); default: a local Ray")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="episodes at once (default: every CPU; without --address, the local Ray's CPUs)")
    p.add_argument("--dashboard", action="store_true",
                   help="start the Ray dashboard with the local Ray (needs `pip install \"ray[default]\"`)")
    p.add_argument("--view", action="append", help="a camera or virtual view painted into the dataset; repeatable")
    p.add_argument("--view-tasks", action="store_true",
                   help="paint each episode's views as Ray tasks of their own (side by side on free CPUs), not "
                        "one after the other in the episode's task")  # fmt: skip
    p.add_argument("--size", type=int, default=224, help="image size of the dataset's views (square, px)")
    p.add_argument("--fit", choices=["pad", "crop", "stretch"], default="pad")
    add_background(p)
    p.add_argument("--data-files-size-in-mb", type=float, default=100, metavar="MB",
                   help="LeRobot v3.0 data files are packed up to this size (default 100)")
    p.add_argument("--video-files-size-in-mb", type=float, default=200, metavar="MB",
                   help="LeRobot v3.0 video files are packed up to this size (default 200)")
    add_state_dir(p)
    p.set_defaults(func=cmd_batch)
