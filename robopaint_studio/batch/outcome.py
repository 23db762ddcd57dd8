"""What one episode of a batch came to (:class:`EpisodeOutcome`), as a Ray task returns it to the driver and as
the run report and the batch manifest keep it."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from ..triage.records import EpisodeCheck

__all__ = ["DONE", "FAILED", "EpisodeOutcome"]

#: every step asked for finished (its outputs committed)
DONE = "done"
#: a step failed: ``error`` says why; the other episodes go on
FAILED = "failed"


@dataclass
class EpisodeOutcome:
    """One episode's result in a batch."""

    #: the episode's path relative to the batch's folder (the review store's key), POSIX style
    episode: str
    #: :data:`DONE` or :data:`FAILED`
    status: str
    #: why it failed (the whole message), None when done
    error: str | None = None
    #: s, wall-clock time inside the task (its own work)
    seconds: float = 0.0
    #: s, CPU time of the task (all its threads and child processes): over ``seconds`` it used more than one CPU
    cpu_seconds: float = 0.0
    #: s, from the driver's submission to its result back in the driver (queueing, scheduling, transfer included)
    wall_seconds: float = 0.0
    #: source frames of the episode (0 when it could not be read)
    frames: int = 0
    #: tries of the task (a worker that died costs one; Ray retries it)
    attempts: int = 1
    #: the export's "exported" / "skipped" (already there); None when no export step ran
    export: str | None = None
    #: the committed LeRobot shard's folder name under ``OUT/.batch/shards`` (None: no LeRobot output)
    shard: str | None = None
    #: the DF-2R file written, relative to OUT (None: none)
    df2r: str | None = None
    #: warnings of the export (occlusion, frames dropped, physics not run)
    warnings: list[str] = field(default_factory=list)
    #: MB, the peak resident memory of the worker process that ran it, so far
    worker_peak_rss_mb: float | None = None
    #: the Ray node id that ran it (its host name when run outside Ray)
    node: str = ""
    #: the check step's record (kept out of the JSON: the review store holds it)
    check: EpisodeCheck | None = None

    @property
    def ok(self) -> bool:
        return self.status == DONE

    def to_json(self) -> dict[str, Any]:
        """The outcome as JSON-able values, its check as a few headline fields."""
        data = asdict(self)
        check = data.pop("check")
        if check is not None:
            data["check"] = {"error": check["error"], "flags": len(check["flags"]), "preset": check["preset"]}
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> EpisodeOutcome:
        """An outcome as :meth:`to_json` wrote it (its check not restored: the review store holds it)."""
        known = {k: v for k, v in data.items() if k in cls.__dataclass_fields__ and k != "check"}
        return cls(**known)
