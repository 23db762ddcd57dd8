"""The command line's progress (tqdm): a bar redrawn in place on a terminal; off a terminal (a log file, a pipe,
CI) no ``\\r`` redraws at all, one plain line per stage when it ends."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
import threading

from robopaint_studio.cli import ProgressBar

#: ``stage: done/total (percent) in seconds``, the one line a stage leaves off a terminal.
STAGE_LINE = re.compile(r"^(?P<stage>.+): (?P<done>\d+)/(?P<total>\d+) \((?P<pct>\d+)%\) in \d+\.\d s$", re.MULTILINE)
#: A carriage return that is not the terminal's end of line: the bar redrawn in place.
REDRAW = re.compile(r"\r(?!\n)")


def test_off_a_terminal_each_stage_is_one_plain_line():
    out = io.StringIO()
    with ProgressBar(out) as bar:
        assert not bar.interactive
        for i in range(101):
            bar("solve right hand", i, 100)
        bar("write DF-2R", 0, 3)
        bar("write DF-2R", 2, 3)
    text = out.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert len(lines) == 2, lines
    first, second = (STAGE_LINE.match(line) for line in lines)
    assert first and first["stage"] == "solve right hand" and first["done"] == first["total"] == "100"
    assert first["pct"] == "100"
    assert second and second["stage"] == "write DF-2R" and (second["done"], second["total"], second["pct"]) == (
        "2",
        "3",
        "67",
    )
    bar.finish()  # a second finish writes nothing more
    assert out.getvalue() == text


def test_each_finished_item_is_one_line_off_a_terminal_and_above_the_bar_on_one():
    out = io.StringIO()
    with ProgressBar(out) as bar:
        bar("check episodes", 0, 2)
        bar.item("holds  a.hdf5")
        bar("check episodes", 1, 2)
        bar.item("FAILED  b.hdf5: broken")
        bar("check episodes", 2, 2)
    lines = out.getvalue().splitlines()
    assert lines[:2] == ["holds  a.hdf5", "FAILED  b.hdf5: broken"] and STAGE_LINE.match(lines[2]) and len(lines) == 3
    master, slave = os.openpty()
    got = bytearray()
    reader = threading.Thread(target=_read_all, args=(master, got))
    reader.start()
    with open(slave, "w") as stream, ProgressBar(stream) as bar:
        bar("check episodes", 0, 2)
        bar.item("holds  a.hdf5")
        bar("check episodes", 2, 2)
    reader.join(10)
    os.close(master)
    text = got.decode()
    assert "holds  a.hdf5" in text and REDRAW.search(text) and "2/2" in text


def _read_all(fd: int, into: bytearray) -> None:
    while True:
        try:
            chunk = os.read(fd, 65536)
        except OSError:  # EIO: the other side closed
            return
        if not chunk:
            return
        into += chunk


def test_on_a_terminal_it_is_a_bar_redrawn_in_place():
    master, slave = os.openpty()
    got = bytearray()
    reader = threading.Thread(target=_read_all, args=(master, got))
    reader.start()
    with open(slave, "w") as stream, ProgressBar(stream) as bar:
        assert bar.interactive
        for i in range(11):
            bar("solve right hand", i, 10)
        bar("write DF-2R", 1, 1)
    reader.join(10)
    os.close(master)
    text = got.decode()
    assert REDRAW.search(text) and "solve right hand" in text and "10/10" in text and "100%|" in text
    assert "write DF-2R" in text and "1/1" in text
    assert not STAGE_LINE.search(text.replace("\r", "\n"))  # the bar, not the plain lines


def _cli(*args: str, stderr: int | None = subprocess.PIPE) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "robopaint_studio.cli", *args], stdout=subprocess.PIPE,
                          stderr=stderr, text=True, timeout=600)  # fmt: skip


def test_cli_with_stderr_not_a_terminal_writes_no_redraws(sample, tmp_path):
    result = _cli("log", str(sample), "-o", str(tmp_path / "piped.rrd"), "--no-overlays")
    assert result.returncode == 0, result.stderr
    assert "\r" not in result.stderr
    stages = [m for m in map(STAGE_LINE.match, result.stderr.splitlines()) if m]
    # one line per stage, when it ends: the logging, and the default --video av1's re-encode of each camera
    names = [m["stage"] for m in stages]
    assert names.count("logging") == 1 and len(set(names)) == len(names), result.stderr
    assert all(n == "logging" or n.startswith("av1 ") for n in names), names
    assert len(names) > 1, "no re-encode stage: the default --video is av1"
    assert all(m["done"] == m["total"] and m["pct"] == "100" for m in stages), result.stderr
    assert "wrote" in result.stdout


def test_cli_under_a_pseudo_terminal_shows_the_bar(sample, tmp_path):
    master, slave = os.openpty()
    got = bytearray()
    reader = threading.Thread(target=_read_all, args=(master, got))
    reader.start()
    try:
        result = _cli("log", str(sample), "-o", str(tmp_path / "tty.rrd"), "--no-overlays", stderr=slave)
    finally:
        os.close(slave)
        reader.join(10)
        os.close(master)
    text = got.decode(errors="replace")
    assert result.returncode == 0, text
    assert REDRAW.search(text) and "logging" in text and "100%|" in text
    assert not STAGE_LINE.search(text.replace("\r", "\n"))
