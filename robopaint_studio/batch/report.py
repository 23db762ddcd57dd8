"""A batch's run report: ``OUT/batch_report.json`` (every episode's status, error, seconds, frames, attempts) and
the summary the command prints (:class:`BatchReport`)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..atomic import atomic_write_text
from .outcome import EpisodeOutcome

__all__ = ["REPORT_NAME", "BatchCounts", "BatchReport"]

REPORT_NAME = "batch_report.json"


@dataclass(frozen=True)
class BatchCounts:
    """Where a batch stands, for its progress bar: episodes ``done``, ``failed``, ``running`` of ``total``,
    ``frames`` done, ``seconds`` since it started."""

    total: int
    done: int
    failed: int
    running: int
    frames: int
    seconds: float

    @property
    def finished(self) -> int:
        return self.done + self.failed


@dataclass
class BatchReport:
    """What a batch did."""

    #: the batch's folder of episodes (absolute)
    folder: Path
    #: its output folder
    out: Path
    #: the steps run, in order
    steps: tuple[str, ...]
    #: per episode (key: path relative to the folder), sorted by key
    episodes: dict[str, EpisodeOutcome] = field(default_factory=dict)
    #: the packed LeRobot dataset (None: no LeRobot output, or nothing to pack)
    lerobot: Path | None = None
    #: the DF-2R folder (None: not written)
    df2r: Path | None = None
    #: episodes already done by an earlier run of this batch (resumed from its manifest), not run again
    resumed: int = 0
    #: s, the run's wall-clock time
    seconds: float = 0.0
    #: CPUs and nodes of the Ray it ran on, its dashboard's URL
    cluster: dict[str, Any] = field(default_factory=dict)
    #: the pack's figures (episodes, frames, files, seconds), None when nothing was packed
    pack: dict[str, Any] | None = None
    #: s, planning (every episode's review, parameters and views read) before the first task
    plan_seconds: float = 0.0
    #: s, the driver's CPU time while the tasks ran (submitting, collecting, the store, the manifest)
    driver_cpu_seconds: float = 0.0

    @property
    def failed(self) -> list[str]:
        return [k for k, o in self.episodes.items() if not o.ok]

    @property
    def path(self) -> Path:
        return self.out / REPORT_NAME

    def to_json(self) -> dict[str, Any]:
        return {
            "folder": str(self.folder), "out": str(self.out), "steps": list(self.steps),
            "lerobot": None if self.lerobot is None else str(self.lerobot),
            "df2r": None if self.df2r is None else str(self.df2r),
            "resumed": self.resumed, "seconds": self.seconds, "cluster": self.cluster, "pack": self.pack,
            "plan_seconds": self.plan_seconds, "driver_cpu_seconds": self.driver_cpu_seconds,
            "totals": self.totals(),
            "episodes": {k: self.episodes[k].to_json() for k in sorted(self.episodes)},
        }  # fmt: skip

    def totals(self) -> dict[str, int]:
        done = sum(1 for o in self.episodes.values() if o.ok)
        return {"episodes": len(self.episodes), "done": done, "failed": len(self.episodes) - done,
                "frames": sum(o.frames for o in self.episodes.values() if o.ok)}  # fmt: skip

    def write(self) -> Path:
        """``OUT/batch_report.json`` (atomically)."""
        self.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.path, json.dumps(self.to_json(), indent=1, allow_nan=True) + "\n")
        return self.path

    def summary(self) -> str:
        """The printed summary: one line per failed episode with its error, then the totals and where it went."""
        lines = []
        for key in self.failed:
            error = (self.episodes[key].error or "").splitlines()
            lines.append(f"   FAILED  {key}: {error[0] if error else 'unknown error'}")
        t = self.totals()
        rate = 60.0 * (t["done"] - self.resumed) / self.seconds if self.seconds > 0 else 0.0
        lines.append(f"{t['episodes']} episode(s): {t['done']} done ({self.resumed} from an earlier run), "
                     f"{t['failed']} failed; {t['frames']} frames; {self.seconds:.1f} s ({rate:.1f} episodes/min)")
        for label, where in (("LeRobot dataset", self.lerobot), ("DF-2R files", self.df2r)):
            if where is not None:
                lines.append(f"{label}: {where}")
        lines.append(f"report: {self.path}")
        return "\n".join(lines)
