"""The driver's record of a batch, ``OUT/.batch/manifest.json``: the run's settings and each finished episode's
outcome, rewritten atomically after an episode finishes (at most once per ``save_every_s``, and at the end: with
thousands of workers a rewrite per episode would be the driver's bottleneck), so a driver killed at any point
loses at most the episodes of the last second and those in flight; their shards are committed, so a re-run's
task finds them at once. Re-running the same batch skips those done and ends with the same dataset as an
uninterrupted run."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..atomic import atomic_write_text
from ..errors import RobopaintError
from ..export.episode_shards import batch_dir
from .outcome import EpisodeOutcome

__all__ = ["BatchManifest", "BatchManifestError"]

_VERSION = 1


class BatchManifestError(RobopaintError, ValueError):
    """``OUT/.batch/manifest.json`` is unreadable, or belongs to a batch run with other settings."""


@dataclass
class BatchManifest:
    """The batch at ``out``: its ``settings`` (what decides the outputs) and the ``episodes`` finished, by key."""

    out: Path
    settings: dict[str, Any]
    episodes: dict[str, EpisodeOutcome] = field(default_factory=dict)
    #: s, the least time between two rewrites of the file (0: after every episode)
    save_every_s: float = 1.0
    _saved_at: float = field(default=float("-inf"), repr=False)

    @property
    def path(self) -> Path:
        return batch_dir(self.out) / "manifest.json"

    @classmethod
    def open(cls, out: Path, settings: dict[str, Any]) -> BatchManifest:
        """The manifest of ``out`` (a new one when there is none); refused when it was made with other
        ``settings`` (JSON-able), which would mix two exports in one dataset."""
        manifest = cls(Path(out), json.loads(json.dumps(settings)))
        try:
            text = manifest.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return manifest
        try:
            data = json.loads(text)
            kept = data["settings"]
            episodes = {k: EpisodeOutcome.from_json(v) for k, v in data["episodes"].items()}
        except (ValueError, KeyError, TypeError) as exc:
            raise BatchManifestError(f"{manifest.path}: not a batch manifest ({exc})") from exc
        if kept != manifest.settings:
            raise BatchManifestError(
                f"{manifest.path}: this output was made by a batch with other settings ({kept}, not "
                f"{manifest.settings}): use another -o OUT, or remove {batch_dir(out)} to start again"
            )
        manifest.episodes = episodes
        return manifest

    def done(self, episode: str) -> EpisodeOutcome | None:
        """The outcome of ``episode`` when it finished every step (its outputs are committed), else None."""
        outcome = self.episodes.get(episode)
        return outcome if outcome is not None and outcome.ok else None

    def record(self, outcome: EpisodeOutcome) -> None:
        """Keep ``outcome``; write the manifest (atomically) unless it was written less than ``save_every_s`` ago
        (:meth:`save` at the end writes what is left)."""
        self.episodes[outcome.episode] = outcome
        if time.monotonic() - self._saved_at >= self.save_every_s:
            self.save()

    def save(self) -> None:
        """Write the manifest now (atomically)."""
        self._saved_at = time.monotonic()
        data = {"version": _VERSION, "settings": self.settings,
                "episodes": {k: self.episodes[k].to_json() for k in sorted(self.episodes)}}  # fmt: skip
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.path, json.dumps(data, indent=1, sort_keys=True, allow_nan=True) + "\n")
