"""``export``: reviewed episodes to a LeRobot dataset and/or DF-2R files."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from .common import AddCommand, UsageError, add_background, add_state_dir, state_for
from .progress import ProgressBar

if TYPE_CHECKING:
    from ..export.run import ExportPlan, ExportReport

__all__ = ["cmd_export", "export_totals", "register"]


def cmd_export(args: argparse.Namespace) -> int:
    from ..export.outputs import OutputError
    from ..export.run import export_episodes, plan_export

    if not args.path.exists():
        raise UsageError(f"{args.path}: no such episode or folder")
    version = {"3.0": "v3.0", "2.1": "v2.1"}[args.lerobot_version]
    status = None if args.status == "any" else args.status
    # what will be written, said before it starts (episodes, parameters with their preset, views)
    plan = plan_export(args.path, status=status, views=args.view or (), params=args.params,
                       accept_anomalies=args.accept_anomalies, state=state_for(args.path, args.state_dir))  # fmt: skip
    print(plan.describe(), flush=True)
    if args.dry_run:
        return 1 if plan.refused else 0
    if not 0.0 <= args.occlusion_threshold <= 1.0:
        raise UsageError(f"--occlusion-threshold must be in 0..1, not {args.occlusion_threshold}")
    with ProgressBar() as bar:
        try:
            report = export_episodes(args.path, args.out, format=args.format, plan=plan, fps=args.fps,
                                     size=args.size, fit=args.fit, lerobot_version=version,
                                     link_cameras=args.link_cameras, occlusion_threshold=args.occlusion_threshold,
                                     refuse_occluded=args.refuse_occluded, skip_bad_frames=args.skip_bad_frames,
                                     background=args.background,
                                     overwrite=args.overwrite, accept_anomalies=args.accept_anomalies,
                                     data_files_size_in_mb=args.data_files_size_in_mb,
                                     video_files_size_in_mb=args.video_files_size_in_mb, progress=bar)  # fmt: skip
        except OutputError as exc:  # found before any work: nothing written
            raise UsageError(str(exc)) from None
    for name, state in report.episodes.items():
        print(f"{state:>9}  {name}" if not state.startswith("failed") else f"   FAILED  {name}: {state[8:]}")
        if not state.startswith("failed: occluded"):  # a refusal already says which views and frames
            for warning in report.warnings.get(name, ()):
                print(f"           warning: {warning}")
    for line in plan.describe_skipped():
        print(line)
    if not report.episodes:
        print(f"no episodes with review status {args.status!r} under {args.path}")
    for label, where in (("LeRobot dataset", report.lerobot), ("DF-2R files", report.df2r)):
        if where is not None:
            print(f"{label}: {where}")
    print(export_totals(report, plan))
    if report.stopped is not None:  # the one line that says why (the summary above says what was done)
        print(f"error: {report.stopped}", file=sys.stderr)
    return 1 if report.failed or report.stopped is not None else 0


def export_totals(report: ExportReport, plan: ExportPlan) -> str:
    """Every input counted: ``"3 file(s): 1 exported, 1 skipped, 1 failed"``."""
    states = list(report.episodes.values())
    exported = sum(1 for s in states if s == "exported")
    failed = sum(1 for s in states if s.startswith("failed"))
    skipped = len(states) - exported - failed + len(plan.skipped)
    return f"{len(states) + len(plan.skipped)} file(s): {exported} exported, {skipped} skipped, {failed} failed"


def register(add_command: AddCommand) -> None:
    """The ``export`` subcommand."""
    p = add_command("export", help="export reviewed episodes as a LeRobot dataset and/or DF-2R files")
    p.add_argument("path", type=Path, help="a folder of episodes (or one episode)")
    p.add_argument("-o", "--out", type=Path, required=True, help="output folder (lerobot/ and df2r/ inside)")
    p.add_argument("--format", choices=["lerobot", "df2r", "both"], default="lerobot")
    p.add_argument("--status", choices=["approved", "rejected", "needs_work", "unreviewed", "any"],
                   default="approved", help="which episodes, by review status (default: approved)")
    p.add_argument("--view", action="append", help="a camera or virtual view painted into the dataset; repeatable")
    p.add_argument("--fps", type=float, default=None, help="must match the episodes' rate (no resampling)")
    p.add_argument("--size", type=int, default=224, help="image size of the dataset's views (square, px)")
    p.add_argument("--fit", choices=["pad", "crop", "stretch"], default="pad",
                   help="how a view fills the square: whole with black bars (pad, default), its centre (crop), "
                        "or resized out of its aspect (stretch)")  # fmt: skip
    add_background(p)
    p.add_argument("--lerobot-version", choices=["3.0", "2.1"], default="3.0")
    p.add_argument("--link-cameras", action="store_true", help="DF-2R: link the source's cameras instead of copying")
    p.add_argument("--params", choices=["approved", "preset"], default="approved",
                   help="retarget each episode with the parameters it was approved with (default; an approval "
                        "whose parameters are unknown is refused) or with its object's preset")  # fmt: skip
    p.add_argument("--occlusion-threshold", type=float, default=0.3, metavar="FRACTION",
                   help="warn about frames where the arm hides more than this fraction of the hand or an object in "
                        "a painted view (default 0.3; measured every 3rd frame)")  # fmt: skip
    p.add_argument("--refuse-occluded", action="store_true",
                   help="fail an episode with such frames instead of writing it")  # fmt: skip
    p.add_argument("--skip-bad-frames", action="store_true",
                   help="export an episode whose retargeted values are not finite (NaN) in some frames without "
                        "those frames (LeRobot; the DF-2R file keeps and lists them) instead of refusing it")
    p.add_argument("--overwrite", action="store_true",
                   help="replace DF-2R files at the output paths that robopaint_studio did not write (refused "
                        "otherwise)")  # fmt: skip
    p.add_argument("--accept-anomalies", action="store_true",
                   help="export episodes whose data the reader had to ignore or could not lay out (a stream of the "
                        "wrong shape, tactile without its layout, a clock that goes back, unusable calibration: "
                        "`inspect` lists them) as read, instead of refusing them")  # fmt: skip
    p.add_argument("--data-files-size-in-mb", type=float, default=100, metavar="MB",
                   help="LeRobot v3.0 data files are packed up to this size (default 100; as batch's)")
    p.add_argument("--video-files-size-in-mb", type=float, default=200, metavar="MB",
                   help="LeRobot v3.0 video files are packed up to this size (default 200; as batch's)")
    p.add_argument("--dry-run", action="store_true", help="print what would be exported, write nothing")
    add_state_dir(p)
    p.set_defaults(func=cmd_export)
