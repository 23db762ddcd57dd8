"""``robopaint-studio serve`` as a real process, for tests that drive it the way a person or an attacker would."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

__all__ = ["serve_process"]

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
