"""``check``: triage a folder (anomalies, retargeting, arm reach, physics replay, quality flags, a report), or
with ``--anomalies-only`` just list each episode's anomalies and what an export would refuse."""

from __future__ import annotations

import argparse
import getpass
from pathlib import Path
from typing import TYPE_CHECKING

from ..review.records import STATUSES
from .common import AddCommand, UsageError, add_state_dir, state_for
from .progress import ProgressBar

if TYPE_CHECKING:
    from ..triage import EpisodeCheck, FolderCheck

__all__ = ["cmd_check", "describe_check", "register"]

STATUS_CHOICES = STATUSES


def describe_check(check: EpisodeCheck) -> str:
    """One line per finished episode: its verdict and headline numbers, or why it could not be checked."""
    if check.error is not None:
        return f"    FAILED  {check.episode}: {check.error}"
    verdict = {True: "holds", False: "fails", None: "no physics"}[check.success]
    parts = []
    for key, label in (("sim_contact_error_mean_mm", "contact error"), ("object_pos_dev_max_mm", "deviation max")):
        value = check.number(key)
        if value is not None:
            parts.append(f"{label} {value:.1f} mm")
    parts.append(f"{len(check.flags)} flags")
    if check.reused_from is not None:
        parts.append(f"unchanged since the check of {check.reused_from}")
    return f"{verdict:>10}  {check.episode}: " + ", ".join(parts)


def _totals(run: FolderCheck) -> str:
    failed = sum(1 for c in run.checks if c.error is not None)
    held = sum(1 for c in run.checks if c.success is True)
    fails = sum(1 for c in run.checks if c.success is False)
    rest = len(run.checks) - failed - held - fails
    return (f"{len(run.checks)} episode(s): {held} hold, {fails} fail, {rest} not simulated, {failed} could not be "
            "checked")  # fmt: skip


def cmd_check(args: argparse.Namespace) -> int:
    if args.anomalies_only:
        return _list_anomalies(args)
    from ..review import StateDir, open_store
    from ..triage import (
        CheckOptions,
        TriageInputError,
        check_folder,
        prepare_report_dir,
        write_csv,
        write_html,
        write_json,
    )

    src = Path(args.path).expanduser().resolve()
    if not src.exists():
        raise UsageError(f"{args.path}: no such episode or folder")
    state = state_for(src, args.state_dir) or StateDir.locate(src)
    relative = src.relative_to(state.data)
    out = args.out if args.out is not None else state.check_reports / relative
    try:
        prepare_report_dir(Path(out))
        store = open_store(state)
    except TriageInputError as exc:
        raise UsageError(str(exc) + ("" if args.out else "; give -o REPORT_DIR or --state-dir DIR")) from None
    try:
        with ProgressBar() as bar:
            run = check_folder(src, state=state, store=store, user=args.user or getpass.getuser(),
                               statuses=args.status or (), workers=args.workers,
                               options=CheckOptions(check_video=not args.no_video, arm=args.arm),
                               skip_unchanged=args.skip_unchanged, progress=bar,
                               on_result=lambda c: bar.item(describe_check(c)))  # fmt: skip
    except TriageInputError as exc:
        raise UsageError(str(exc)) from None
    finally:
        store.close()
    written = [write_json(run, Path(out)), write_csv(run, Path(out)), write_html(run, Path(out))]
    if not run.checks:
        print(f"no episodes with review status {' or '.join(args.status)} under {args.path}" if args.status
              else f"no episodes under {args.path}")  # fmt: skip
    print(_totals(run))
    if run.store_note is None:
        print(f"checks and quality flags saved in the review store {store.path}")
    else:
        print(f"not saved in the review store: {run.store_note}")
    print("report: " + ", ".join(str(p) for p in written))
    return 0


def _list_anomalies(args: argparse.Namespace) -> int:
    """Every episode of a folder (or one file) with its anomalies; exit 1 when an export would refuse one."""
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
    """The ``check`` subcommand."""
    p = add_command("check", help="triage episodes: anomalies, retargeting, arm reach and physics, with a report")
    p.add_argument("path", type=Path, help="a folder of episodes (searched recursively) or one episode")
    p.add_argument("--status", nargs="+", action="extend", choices=STATUS_CHOICES, metavar="STATUS",
                   help=f"only episodes of these review statuses ({', '.join(STATUS_CHOICES)}; default: all); "
                        "give PATH before it")  # fmt: skip
    p.add_argument("-o", "--out", type=Path, default=None, metavar="REPORT_DIR",
                   help="folder of report.html, report.csv and report.json (default: check/ in the review state: "
                        "<folder>/.robopaint/check/, or DIR/check/ with --state-dir)")  # fmt: skip
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes (default: one per core, at most one per episode)")
    p.add_argument("--user", default=None, help="name recorded with the checks (default: login name)")
    p.add_argument("--arm", default="ur5", help="the arm whose reach is checked (ur5, panda or an arm URDF)")
    p.add_argument("--no-video", action="store_true", help="skip indexing the video payloads")
    p.add_argument("--skip-unchanged", action="store_true",
                   help="do not check again an episode whose last check is of the same file with the same "
                        "parameters, options and program version: report its stored results")  # fmt: skip
    p.add_argument("--anomalies-only", action="store_true",
                   help="only list each episode's anomalies, marking those an export refuses; exit 1 when any "
                        "episode would be refused (no retargeting, physics, report or store)")  # fmt: skip
    add_state_dir(p)
    p.set_defaults(func=cmd_check)
