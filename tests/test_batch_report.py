"""The run report: ``OUT/batch_report.json`` with every episode's status, error, seconds, frames and attempts,
totals counting done frames only, and a summary naming each failed episode with the first line of its error."""

from __future__ import annotations

import json
from pathlib import Path

from robopaint_studio.batch import REPORT_NAME, BatchCounts, BatchReport, EpisodeOutcome


def test_report_json_and_summary(tmp_path: Path) -> None:
    report = BatchReport(folder=tmp_path / "in", out=tmp_path / "out", steps=("check", "export"),
                         lerobot=tmp_path / "out" / "lerobot", resumed=1, seconds=30.0)  # fmt: skip
    report.episodes = {
        "a.hdf5": EpisodeOutcome(episode="a.hdf5", status="done", seconds=9.0, wall_seconds=9.2, frames=45),
        "b.hdf5": EpisodeOutcome(episode="b.hdf5", status="failed", error="b.hdf5: broken\nmore", frames=45),
        "c.hdf5": EpisodeOutcome(episode="c.hdf5", status="done", seconds=8.0, frames=40, attempts=2),
    }
    path = report.write()
    assert path == tmp_path / "out" / REPORT_NAME
    saved = json.loads(path.read_text())
    assert saved["totals"] == {"episodes": 3, "done": 2, "failed": 1, "frames": 85}
    assert saved["steps"] == ["check", "export"] and saved["lerobot"] == str(tmp_path / "out" / "lerobot")
    c = saved["episodes"]["c.hdf5"]
    assert (c["status"], c["attempts"], c["frames"], c["seconds"]) == ("done", 2, 40, 8.0)
    assert saved["episodes"]["b.hdf5"]["error"] == "b.hdf5: broken\nmore"
    summary = report.summary()
    assert "   FAILED  b.hdf5: b.hdf5: broken\n" in summary and "more" not in summary
    assert "3 episode(s): 2 done (1 from an earlier run), 1 failed; 85 frames; 30.0 s (2.0 episodes/min)" in summary
    assert report.failed == ["b.hdf5"]


def test_counts_finished() -> None:
    counts = BatchCounts(total=5, done=2, failed=1, running=2, frames=90, seconds=3.0)
    assert counts.finished == 3
