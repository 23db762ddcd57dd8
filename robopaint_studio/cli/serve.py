"""``serve`` (and ``robopaint-studio`` alone): the review workstation in the browser (viser)."""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import time
from pathlib import Path

from .common import AddCommand, UsageError, add_state_dir, bundled_sample_path

__all__ = ["cmd_default", "cmd_serve", "limit_malloc_arenas", "register"]


def limit_malloc_arenas(n: int = 2) -> None:
    """Ask glibc for at most ``n`` malloc arenas (before any thread starts): the server's threads (viser,
    renderer, camera decoders, proxy builders, solver) would each grow an arena of their own and keep it,
    which cost ~150 MB of resident memory on a --full episode. No-op where glibc is not the allocator."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6").mallopt(-8, n)  # M_ARENA_MAX


def cmd_serve(args: argparse.Namespace) -> int:
    limit_malloc_arenas()
    from ..app.server import start_studio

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


def cmd_default(args: argparse.Namespace) -> int:
    """``robopaint-studio`` without a command: serve the bundled sample on loopback, port 8080."""
    args.path, args.host, args.port, args.allow_remote, args.user = None, "127.0.0.1", 8080, False, None
    args.hand_urdf = args.glove_urdf = args.state_dir = None
    args.allow_origin = []
    return cmd_serve(args)


def register(add_command: AddCommand) -> None:
    """The ``serve`` subcommand."""
    p = add_command("serve", help="open the review workstation in the browser (viser)")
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
    add_state_dir(p)
    p.set_defaults(func=cmd_serve)
