"""``robopaint-studio serve`` as a real process, for tests that drive it the way a person or an attacker would."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

__all__ = ["Served", "serve_process", "serving_episode"]

REPO = Path(__file__).resolve().parents[1]


def serve_process(
    path: Path, port: int, *args: str, user: str = "e2e", timeout_s: float = 240.0
) -> subprocess.Popen[str]:
    """Start ``robopaint-studio serve PATH --port PORT ARGS...`` in its own session (so a kill takes all of it);
    returns once it prints its address. Its output keeps being drained into ``proc.output`` (a list of lines)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "robopaint_studio", "serve", str(path), "--port", str(port), "--user", user, *args],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
    )  # fmt: skip
    assert proc.stdout is not None
    lines: list[str] = []
    proc.output = lines  # type: ignore[attr-defined]
    deadline = time.monotonic() + timeout_s
    for line in proc.stdout:
        lines.append(line)
        if line.startswith("robopaint studio: http"):
            # keep draining its output so the server never blocks on a full pipe
            threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()  # type: ignore[arg-type]
            return proc
        if time.monotonic() > deadline:
            break
    proc.kill()
    raise AssertionError("the studio did not start:\n" + "".join(lines[-40:]))


class Served(NamedTuple):
    """A running ``serve`` process: its address, port and process (``proc.output``: its lines so far)."""

    url: str
    port: int
    proc: subprocess.Popen[str]


@contextlib.contextmanager
def serving_episode(episode: Path, folder: Path, *args: str) -> Iterator[Served]:
    """``serve`` on ``folder`` (created) holding a link to ``episode``, with ``args``; stopped (SIGTERM to its
    session) when the block ends."""
    from tests.browser import free_port

    folder.mkdir(parents=True)
    os.symlink(episode, folder / episode.name)
    port = free_port()
    proc = serve_process(folder / episode.name, port, *args)
    try:
        yield Served(f"http://localhost:{port}", port, proc)
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(30)
