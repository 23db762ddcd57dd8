"""``manifest.json`` at the dataset root: the export's commit log and resume key.

One entry per exported episode (ordered by ``episode_index``): the source path, the review status / user / time
it was exported under, the retargeting ``params_hash``, the ``export_hash`` (params hash + export settings: what
decides whether a re-run can skip it), ``n_frames``, the relative paths of its files and a ``content_hash``
(SHA-256 over those files' names and bytes), and ``occlusion``: how much the arm hid of the hand and the objects
in each painted view, measured before painting (``{view: {"hand_hidden_mean", "hand_hidden_max",
"object_hidden_max", "flagged_frames", "threshold", "stride"}}``; absent in manifests written before it was
recorded, and then None); ``dropped_frames``: the source frames left out for non-finite values
(``--skip-bad-frames``; absent when none); ``physics``: the physics check's per-episode numbers
(:data:`robopaint_studio.physics.SUMMARY_FIELDS` and which hand, object and parameters; absent when it could not
run). Written atomically (temporary file + rename); an episode counts as
exported only once its entry is in the manifest, so a killed export loses at most the episode in progress.
No wall-clock time is recorded by the exporter itself, so a resumed export ends byte-identical to an
uninterrupted one.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from robopaint_studio.atomic import atomic_write_text

__all__ = ["MANIFEST_NAME", "Manifest", "ManifestEntry", "content_hash"]

MANIFEST_NAME = "manifest.json"
MANIFEST_VERSION = 1


@dataclass(frozen=True)
class ManifestEntry:
    """One exported episode (see the module docstring)."""

    episode_index: int
    source: str
    task: str
    n_frames: int
    params_hash: str
    export_hash: str
    content_hash: str
    files: tuple[str, ...]
    review_status: str | None = None
    review_user: str | None = None
    review_time: str | None = None
    #: per painted view: hidden fractions (mean / max, None: never in view) and the frames over ``threshold``,
    #: measured every ``stride``-th frame; None: not measured (older manifests)
    occlusion: dict[str, dict[str, Any]] | None = None
    #: the source frames left out of the episode (non-finite values, ``--skip-bad-frames``); None: none
    dropped_frames: list[int] | None = None
    #: the physics check's summary (success, contact error, deviation, ...); None: not run
    physics: dict[str, Any] | None = None

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> ManifestEntry:
        return cls(**{**d, "files": tuple(d["files"])})

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["files"] = list(self.files)
        for optional in ("occlusion", "dropped_frames", "physics"):
            if d[optional] is None:
                del d[optional]  # an entry without it is written as before the field existed
        return d


@dataclass
class Manifest:
    """The entries of ``root / manifest.json`` plus the dataset-wide settings they were written with."""

    root: Path
    codebase_version: str
    settings: dict[str, Any] = field(default_factory=dict)
    entries: list[ManifestEntry] = field(default_factory=list)

    @property
    def path(self) -> Path:
        return self.root / MANIFEST_NAME

    @classmethod
    def load(cls, root: str | Path, codebase_version: str) -> Manifest:
        """The manifest under ``root`` (empty if none); raises if it was written for another codebase version."""
        root = Path(root)
        p = root / MANIFEST_NAME
        if not p.exists():
            return cls(root, codebase_version)
        d = json.loads(p.read_text(encoding="utf-8"))
        if d.get("codebase_version") != codebase_version:
            raise ValueError(f"{p} is a {d.get('codebase_version')} export; asked for {codebase_version}")
        entries = [ManifestEntry.from_json(e) for e in d.get("episodes", [])]
        if [e.episode_index for e in entries] != list(range(len(entries))):
            raise ValueError(f"{p}: episode indices are not 0..{len(entries) - 1}")
        return cls(root, codebase_version, d.get("settings", {}), entries)

    def find(self, source: str) -> ManifestEntry | None:
        return next((e for e in self.entries if e.source == source), None)

    def put(self, entry: ManifestEntry) -> None:
        """Add (index == len) or replace (index < len) an entry, then save atomically."""
        if entry.episode_index == len(self.entries):
            self.entries.append(entry)
        elif 0 <= entry.episode_index < len(self.entries):
            self.entries[entry.episode_index] = entry
        else:
            raise ValueError(f"episode index {entry.episode_index} out of 0..{len(self.entries)}")
        self.save()

    def save(self) -> None:
        d = {
            "manifest_version": MANIFEST_VERSION,
            "codebase_version": self.codebase_version,
            "settings": self.settings,
            "episodes": [e.to_json() for e in self.entries],
        }
        atomic_write_text(self.path, json.dumps(d, indent=2) + "\n")


def content_hash(root: Path, files: list[str] | tuple[str, ...]) -> str:
    """SHA-256 (hex) over ``files`` (paths relative to ``root``) in sorted order: each name, NUL, its bytes."""
    h = hashlib.sha256()
    for rel in sorted(files):
        h.update(rel.encode("utf-8") + b"\0")
        with open(root / rel, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()
