"""``robopaint_studio.atomic``: a writer killed outright leaves its temporary file; the next write of the same
file removes it (its writer is gone), and never a live writer's temporary or a file not named like ours."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _dead_pid() -> int:
    """The pid of a process that has ended (not reused this soon: pids count up)."""
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True,
                          check=True)  # fmt: skip
    return int(proc.stdout)


def test_a_killed_writers_temporary_is_removed_by_the_next_write(tmp_path: Path) -> None:
    """SIGKILL a real process while it writes through ``atomic_path``: its temporary stays; the next
    ``atomic_write_text`` of that file removes it and writes the file."""
    from robopaint_studio.atomic import atomic_write_text

    target = tmp_path / "meta" / "stats.json"
    writer = (
        "import sys, time\nfrom robopaint_studio.atomic import atomic_path\n"
        "with atomic_path(sys.argv[1]) as tmp:\n    open(tmp, 'w').write('half')\n    time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", writer, str(target)], cwd=REPO)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not list(target.parent.glob(".stats.json.tmp-*")):
            time.sleep(0.02)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    left = list(target.parent.glob(".stats.json.tmp-*"))
    assert len(left) == 1 and str(proc.pid) in left[0].name, left  # the temp says whose it is

    atomic_write_text(target, "{}")
    assert target.read_text() == "{}"
    assert sorted(p.name for p in target.parent.iterdir()) == ["stats.json"]


def test_only_dead_writers_temporaries_of_the_file_written_are_removed(tmp_path: Path) -> None:
    from robopaint_studio.atomic import atomic_write_text

    dead = _dead_pid()
    done = threading.Event()
    other = threading.Thread(target=done.wait)  # a live writer in this process: another thread, still running
    other.start()
    me = f"{os.getpid()}-{other.ident}"
    names = {
        f".x.json.tmp-robopaint-{dead}-1": False,  # ours, writer gone: removed
        f".x.json.tmp-{dead}-1": False,  # ours, as named before the tag: removed too
        f".x.json.tmp-robopaint-{me}": True,  # a live writer
        f".y.json.tmp-robopaint-{dead}-1": True,  # another file's: not this write's business
        ".x.json.tmp-notours": True,  # not our pattern
        f"x.json.tmp-{dead}-1": True,  # not hidden: not ours
        "notes.txt": True,
    }
    for name in names:
        (tmp_path / name).write_text("keep")
    try:
        atomic_write_text(tmp_path / "x.json", "[]")
    finally:
        done.set()
        other.join()
    kept = {p.name for p in tmp_path.iterdir()}
    assert kept == {n for n, stays in names.items() if stays} | {"x.json"}


def test_stale_temporaries_under_a_folder(tmp_path: Path) -> None:
    from robopaint_studio.atomic import is_temporary_name, remove_stale_temporaries_under

    dead = _dead_pid()
    (tmp_path / "meta").mkdir()
    stale = [tmp_path / f".manifest.json.tmp-robopaint-{dead}-7", tmp_path / "meta" / f".info.json.tmp-{dead}-7"]
    live = tmp_path / "meta" / f".stats.json.tmp-robopaint-{os.getpid()}-{threading.get_ident()}"
    for p in [*stale, live, tmp_path / "meta" / "info.json"]:
        p.write_text("x")
    assert sorted(remove_stale_temporaries_under(tmp_path)) == sorted(stale)
    assert live.exists() and (tmp_path / "meta" / "info.json").exists()
    assert is_temporary_name(live.name) and not is_temporary_name("info.json")
