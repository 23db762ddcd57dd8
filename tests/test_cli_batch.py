"""``robopaint-studio batch``: bad steps or a missing folder are one-line usage errors before Ray starts; off a
terminal the progress is one plain line per finished episode (done / failed / running, throughput, ETA). The
command's real runs (its own local Ray, killed and resumed) are in tests/test_batch_driver.py."""

from __future__ import annotations

import io
from pathlib import Path

from robopaint_studio.batch import BatchCounts
from robopaint_studio.cli import main
from robopaint_studio.cli.batch import BatchBar


def test_usage_errors_before_any_work(tmp_path: Path, capsys) -> None:
    assert main(["batch", str(tmp_path / "missing"), "-o", str(tmp_path / "out")]) == 2
    assert "missing: no such episode or folder" in capsys.readouterr().err
    assert main(["batch", str(tmp_path), "-o", str(tmp_path / "out"), "--steps", "check,paint"]) == 2
    assert "error: steps must be some of check, retarget, export, not check, paint" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_progress_off_a_terminal_is_one_line_per_finished_episode() -> None:
    stream = io.StringIO()
    with BatchBar(stream) as bar:
        bar(BatchCounts(total=4, done=0, failed=0, running=2, frames=0, seconds=1.0))
        bar(BatchCounts(total=4, done=0, failed=0, running=2, frames=0, seconds=2.0))  # nothing new: no line
        bar(BatchCounts(total=4, done=1, failed=0, running=2, frames=45, seconds=30.0))
        bar(BatchCounts(total=4, done=1, failed=1, running=1, frames=45, seconds=45.0))
    lines = stream.getvalue().splitlines()
    assert lines[0] == "batch: 0/4 (done 0, failed 0, running 2, 0 frames/s, 0.0 episodes/min)"
    assert lines[1] == "batch: 1/4 (done 1, failed 0, running 2, 2 frames/s, 2.0 episodes/min, ETA 1.5 min)"
    assert lines[2] == "batch: 2/4 (done 1, failed 1, running 1, 1 frames/s, 2.7 episodes/min, ETA 0.8 min)"
    assert len(lines) == 3


class _Terminal(io.StringIO):
    """A stream that says it is a terminal (as a real one would)."""

    def isatty(self) -> bool:
        return True


def test_progress_on_a_terminal_is_one_bar_with_the_counts() -> None:
    stream = _Terminal()
    with BatchBar(stream) as bar:
        bar(BatchCounts(total=4, done=0, failed=0, running=2, frames=0, seconds=1.0))
        bar(BatchCounts(total=4, done=1, failed=1, running=2, frames=45, seconds=30.0))
        bar.item("     done  episode_000000.hdf5 (45 frames, 9.0 s)")
    text = stream.getvalue()
    assert "batch:  50%" in text and "2/4" in text and "done 1, failed 1, running 2, 2 frames/s" in text
    assert "episode_000000.hdf5 (45 frames, 9.0 s)\n" in text
