"""``robopaint-studio``: the command line.

    robopaint-studio                      serve the bundled sample episode in the browser
    robopaint-studio serve [EPISODE | FOLDER] [--host 127.0.0.1] [--port 8080] [--allow-remote] [--allow-origin URL]
                                          the review workstation (viser) on a folder of episodes
    robopaint-studio sample OUT.hdf5      write a synthetic DF-2 episode
    robopaint-studio inspect EPISODE      summarise an episode and list its anomalies
    robopaint-studio check PATH           every episode's anomalies; exit 1 when an export would refuse one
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

serve, export, render and log take ``--state-dir DIR``: the review store, the sidecars and the GUI's outputs
are kept in DIR instead of the data folder (which is then only read; a read-only folder served without it is
shown read-only).

Errors about the user's data are one line naming the file, the HDF5 path and what was expected; the exit
code is non-zero.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .errors import RobopaintError
from .paths import cache_dir

BUNDLED_SAMPLE_SEED = 0


class UsageError(RobopaintError):
    """Bad input on the command line (a one-line message; exit code 2, nothing written)."""


class ProgressBar:
    """A plain-text progress bar on stderr, redrawn in place with ``\r`` (one line per stage)."""

    def __init__(self, stream=None, width: int = 30) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self._stage: str | None = None
        self._last = -1

    def __call__(self, stage: str, done: int, total: int) -> None:
        if stage != self._stage:
            self.finish()
            self._stage, self._last = stage, -1
        frac = 1.0 if total <= 0 else min(max(done / total, 0.0), 1.0)
        pct = int(frac * 100)
        if pct == self._last:
            return
        self._last = pct
        fill = int(frac * self.width)
        self.stream.write(f"\r{stage:<28} [{'#' * fill}{'.' * (self.width - fill)}] {pct:3d}% {done}/{total}")
        self.stream.flush()

    def finish(self) -> None:
        if self._stage is not None:
            self.stream.write("\n")
            self.stream.flush()
            self._stage = None


def _cached_sample(name: str, what: str, **options: Any) -> Path:
    """A sample episode ``name`` in the user cache, generated with ``SampleOptions(**options)`` on first use."""
    from .sample.generate import SampleOptions, generate_sample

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


def _state(path: Path, state_dir: Path | None) -> Any:
    """The :class:`~.review.state.StateDir` of ``--state-dir`` for ``path`` (created and bound to its data
    folder), None without one (the state is then in the data folder)."""
    if state_dir is None:
        return None
    from .review.state import StateDir, StateDirError

    state = StateDir.locate(path, state_dir)
    try:
        state.prepare()
    except StateDirError as exc:
        raise UsageError(str(exc)) from None
    return state


def _add_state_dir(p: argparse.ArgumentParser) -> None:
    p.add_argument("--state-dir", type=Path, default=None, metavar="DIR",
                   help="keep the review store, the sidecars and the GUI's outputs in DIR instead of the data folder "
                        "(which is then only read: for data on a read-only mount); one DIR per data folder")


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


def _cmd_check(args: argparse.Namespace) -> int:
    """Every episode of a folder (or one file) with its anomalies; exit 1 when any would be refused by an export."""
    from .episode.catalog import scan_folder
    from .episode.inspect import BAD_FRAME_KINDS, blocks_export, episode_anomalies
    from .episode.reader import open_episode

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


def _cmd_retarget(args: argparse.Namespace) -> int:
    from .episode.reader import open_episode
    from .export.outputs import OutputError, check_folder, check_space, estimate_df2r_bytes, write_df2r_isolated
    from .retarget import RetargetInputError, resolve_params, retarget_episode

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
    bar = ProgressBar()
    with open_episode(src) as episode:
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
            # in a child process: HDF5 cannot close a file it failed to write (disk full) without crashing
            write_df2r_isolated(result, episode, out, link_cameras=args.link_cameras, progress=bar)
        except (RetargetInputError, OutputError) as exc:
            raise UsageError(str(exc)) from None
        finally:
            bar.finish()
    for line in result.summary_lines():
        print(line)
    for note in result.notes + [f"{s} hand: {n}" for s, h in result.hands.items() for n in h.notes]:
        print(f"note: {note}")
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB)")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from .render.episode_video import render_episode_video

    if args.out.suffix.lower() != ".mp4":
        raise UsageError(f"{args.out}: the output must be an .mp4 file")
    frames = None
    if args.frames:
        try:
            a, _, b = args.frames.partition(":")
            frames = slice(int(a) if a else None, int(b) if b else None)
        except ValueError:
            raise UsageError(f"--frames {args.frames!r}: expected START:STOP (frame indices)") from None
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
    bar = ProgressBar()
    try:
        out = render_episode_video(args.episode, args.out, views=args.view, preset=args.preset, arm=args.arm,
                                   max_width=args.max_width, frames=frames, background=args.background,
                                   object_colors=colors, progress=bar,
                                   state=_state(args.episode, args.state_dir))  # fmt: skip
    except (KeyError, ValueError) as exc:
        raise UsageError(str(exc.args[0]) if exc.args else str(exc)) from None
    bar.finish()
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB)")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from .export.outputs import OutputError
    from .export.run import export_episodes, plan_export

    if not args.path.exists():
        raise UsageError(f"{args.path}: no such episode or folder")
    version = {"3.0": "v3.0", "2.1": "v2.1"}[args.lerobot_version]
    status = None if args.status == "any" else args.status
    # what will be written, said before it starts (episodes, parameters with their preset, views)
    plan = plan_export(args.path, status=status, views=args.view or (), params=args.params,
                       accept_anomalies=args.accept_anomalies, state=_state(args.path, args.state_dir))  # fmt: skip
    print(plan.describe(), flush=True)
    if args.dry_run:
        return 1 if plan.refused else 0
    if not 0.0 <= args.occlusion_threshold <= 1.0:
        raise UsageError(f"--occlusion-threshold must be in 0..1, not {args.occlusion_threshold}")
    bar = ProgressBar()
    try:
        report = export_episodes(args.path, args.out, format=args.format, plan=plan, fps=args.fps, size=args.size,
                                 fit=args.fit, lerobot_version=version, link_cameras=args.link_cameras,
                                 occlusion_threshold=args.occlusion_threshold, refuse_occluded=args.refuse_occluded,
                                 skip_bad_frames=args.skip_bad_frames, overwrite=args.overwrite,
                                 accept_anomalies=args.accept_anomalies, progress=bar)  # fmt: skip
    except OutputError as exc:  # found before any work: nothing written
        bar.finish()
        raise UsageError(str(exc)) from None
    bar.finish()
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
    print(_export_totals(report, plan))
    if report.stopped is not None:  # the one line that says why (the summary above says what was done)
        print(f"error: {report.stopped}", file=sys.stderr)
    return 1 if report.failed else 0


def _export_totals(report: Any, plan: Any) -> str:
    """Every input counted: ``"3 file(s): 1 exported, 1 skipped, 1 failed"``."""
    states = list(report.episodes.values())
    exported = sum(1 for s in states if s == "exported")
    failed = sum(1 for s in states if s.startswith("failed"))
    skipped = len(states) - exported - failed + len(plan.skipped)
    return f"{len(states) + len(plan.skipped)} file(s): {exported} exported, {skipped} skipped, {failed} failed"


def _cmd_log(args: argparse.Namespace) -> int:
    from .logging import log_episode

    if args.out is None and not args.spawn:
        raise UsageError("give -o OUT.rrd, --spawn, or both")
    if args.out is not None and args.out.suffix != ".rrd":
        raise UsageError(f"{args.out}: the output must be a .rrd file")
    bar = ProgressBar()
    solution: Any = "solve" if args.retarget else None
    robot, painters = None, []
    episode: Any = args.episode
    with contextlib.ExitStack() as stack:
        if args.robot or args.paint:
            from .episode import open_episode
            from .render.episode_video import replay_on_robot
            from .render.preview import Painter
            from .render.views import episode_views, find_view
            from .review.sidecar import EpisodeSidecar

            episode = stack.enter_context(open_episode(args.episode))
            sidecar = EpisodeSidecar.load(args.episode, state=_state(args.episode, args.state_dir))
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
                          overlays=not args.no_overlays, progress=lambda d, n: bar("logging", d, n))  # fmt: skip
    bar.finish()
    if out is not None:
        print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB)")
    return 0


def _limit_malloc_arenas(n: int = 2) -> None:
    """Ask glibc for at most ``n`` malloc arenas (before any thread starts): the server's threads (viser,
    renderer, camera decoders, proxy builders, solver) would each grow an arena of their own and keep it,
    which cost ~150 MB of resident memory on a --full episode. No-op where glibc is not the allocator."""
    import contextlib
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6").mallopt(-8, n)  # M_ARENA_MAX


def _cmd_serve(args: argparse.Namespace) -> int:
    _limit_malloc_arenas()
    from .app.server import start_studio

    path = args.path if args.path is not None else bundled_sample_path()
    try:
        running = start_studio(path, host=args.host, port=args.port, allow_remote=args.allow_remote,
                               allow_origins=args.allow_origin, user=args.user, hand_urdf=args.hand_urdf,
                               glove_urdf=args.glove_urdf, state_dir=args.state_dir)  # fmt: skip
    except (PermissionError, FileNotFoundError, NotADirectoryError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    print(f"robopaint studio: {running.url}  (ready in {running.seconds:.1f} s; Ctrl+C stops)", flush=True)
    # a browser without a GPU draws the 3D view in software; at half resolution each frame costs half
    print(f"  (a browser without a GPU: {running.url}/?fixedDpr=0.5 draws the 3D view faster)", flush=True)
    try:
        while True:
            time.sleep(3600)
    finally:
        running.stop()


def _cmd_default(args: argparse.Namespace) -> int:
    args.path, args.host, args.port, args.allow_remote, args.user = None, "127.0.0.1", 8080, False, None
    args.hand_urdf = args.glove_urdf = args.state_dir = None
    args.allow_origin = []
    return _cmd_serve(args)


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

    p = sub.add_parser("check", help="list every episode's anomalies; exit 1 when an export would refuse one")
    p.add_argument("path", type=Path, help="a folder of episodes (searched recursively) or one episode")
    p.add_argument("--no-video", action="store_true", help="skip indexing the video payloads")
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("serve", help="open the review workstation in the browser (viser)")
    p.add_argument("path", type=Path, nargs="?", default=None,
                   help="a DF-2 episode (opened) or a folder of them (default: the bundled sample)")
    p.add_argument("--host", default="127.0.0.1", help="interface to listen on (default: loopback only)")
    p.add_argument("--port", type=int, default=8080, help="port (the next free one if taken)")
    p.add_argument("--allow-remote", action="store_true", help="allow a --host other than loopback")
    p.add_argument("--allow-origin", action="append", default=[], metavar="ORIGIN",
                   help="also let pages from ORIGIN (scheme://host[:port], e.g. a reverse proxy's address) connect;"
                        " by default only the served address may (repeatable)")
    p.add_argument("--user", default=None, help="reviewer name recorded with every review (default: login name)")
    p.add_argument("--hand-urdf", type=Path, action="append", default=None, help="another DexH13 URDF")
    p.add_argument("--glove-urdf", type=Path, action="append", default=None, help="another glove URDF")
    _add_state_dir(p)
    p.set_defaults(func=_cmd_serve)

    p = sub.add_parser("render", help="paint the robot into views of an episode and write an MP4")
    p.add_argument("episode", type=Path)
    p.add_argument("--view", action="append", required=True,
                   help="a camera (e.g. RGB_Camera0) or a virtual view of the episode's sidecar; repeat for more")
    p.add_argument("-o", "--out", type=Path, required=True, help="the .mp4 to write (views side by side)")
    p.add_argument("--preset", default=None, help="retargeting preset (default: by the episode's object)")
    p.add_argument("--arm", default="ur5", help="arm name (ur5, panda) or an arm URDF path")
    p.add_argument("--max-width", type=int, default=640, help="width of each view's tile (px) at most")
    p.add_argument("--frames", default=None, help="START:STOP observation frames (default: all)")
    p.add_argument("--background", type=Path, default=None,
                   help="an image behind every view instead of its clean plate (e.g. another scene's)")
    p.add_argument("--object-color", action="append", metavar="NAME=R,G,B",
                   help="recolour an object (values 0..1); repeatable")
    _add_state_dir(p)
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("export", help="export reviewed episodes as a LeRobot dataset and/or DF-2R files")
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
    p.add_argument("--dry-run", action="store_true", help="print what would be exported, write nothing")
    _add_state_dir(p)
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("log", help="log an episode to Rerun (.rrd file and/or a spawned viewer)")
    p.add_argument("episode", type=Path)
    p.add_argument("-o", "--out", type=Path, default=None, help="the .rrd file to write")
    p.add_argument("--spawn", action="store_true", help="stream to a Rerun viewer started for it")
    p.add_argument("--retarget", action="store_true", help="also solve and log the DexH13 and its losses")
    p.add_argument("--no-overlays", action="store_true", help="skip the 2D overlays on the camera images")
    p.add_argument("--robot", action="store_true", help="also replay the hand on the arm (retargeting + arm IK)")
    p.add_argument("--paint", action="append", metavar="CAMERA", help="also log the robot painted into CAMERA")
    _add_state_dir(p)
    p.set_defaults(func=_cmd_log)

    p = sub.add_parser("retarget", help="retarget an episode's hands to the DexH13 and write DF-2R")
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
    p.set_defaults(func=_cmd_retarget)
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


if __name__ == "__main__":
    sys.exit(main())
