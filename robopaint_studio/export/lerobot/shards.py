"""The shards a pack merges: LeRobot datasets written by :class:`~.writer.LeRobotWriter`, each read from its
``manifest.json``, ``meta/info.json``, tasks and per-episode records, and checked to be mergeable with the
first: same codebase version, fps, features and export settings (``manifest.settings["export"]``).

Anything else is a :class:`ShardError` naming the shard and what differs or is missing.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from robopaint_studio.errors import RobopaintError

from ..manifest import MANIFEST_NAME, Manifest
from .layout import CODEBASE_VERSIONS, DEFAULT_CHUNK_SIZE, DatasetLayout, Version

__all__ = ["PACKED_SETTING", "Shard", "ShardError", "load_shards"]

#: the manifest setting that marks a packed dataset (its files hold several episodes)
PACKED_SETTING = "packed"


class ShardError(RobopaintError):
    """A shard that cannot be merged: not one of this exporter's datasets, damaged, or unlike the others."""


@dataclass(frozen=True)
class Shard:
    """One shard, as read from its root."""

    #: the dataset root
    root: Path
    #: its manifest (entries in episode order; settings with "export" and "features")
    manifest: Manifest
    #: ``meta/info.json``
    info: dict[str, Any]
    #: its tasks in task-index order (what its ``task_index`` column refers to)
    tasks: list[str]
    #: its per-episode records (``.export/episodes``: episode_index, tasks, length, stats), in episode order
    records: list[dict[str, Any]]

    @property
    def version(self) -> Version:
        """The codebase version ("v3.0" or "v2.1")."""
        version: Version = self.manifest.codebase_version  # type: ignore[assignment]  # checked on load
        return version

    @property
    def layout(self) -> DatasetLayout:
        """Where its files are."""
        return DatasetLayout(self.version, int(self.export_settings.get("chunks_size", DEFAULT_CHUNK_SIZE)))

    @property
    def export_settings(self) -> dict[str, Any]:
        """``manifest.settings["export"]``: the writer's settings (version, fps, encoding, content)."""
        settings: dict[str, Any] = self.manifest.settings.get("export", {})
        return settings

    @property
    def features(self) -> dict[str, Any]:
        """The dataset's features (``info.json``)."""
        features: dict[str, Any] = self.info["features"]
        return features

    @property
    def video_keys(self) -> list[str]:
        """Its video features, in features order."""
        return [k for k, f in self.features.items() if f.get("dtype") == "video"]


def _read_json(path: Path, root: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ShardError(f"shard {root}: {path.relative_to(root)} is missing (expected a dataset written by "
                         "LeRobotWriter)") from None  # fmt: skip
    except (OSError, ValueError) as exc:
        raise ShardError(f"shard {root}: cannot read {path.relative_to(root)}: {exc}") from None


def _read_tasks(root: Path, version: str) -> list[str]:
    meta = root / "meta"
    try:
        if version == "v2.1":
            rows = [json.loads(line) for line in (meta / "tasks.jsonl").read_text(encoding="utf-8").splitlines()]
            by_index = {int(r["task_index"]): str(r["task"]) for r in rows}
        else:
            table = pq.read_table(meta / "tasks.parquet").to_pydict()
            by_index = {int(i): str(t) for i, t in zip(table["task_index"], table["task"], strict=True)}
    except (OSError, ValueError, KeyError) as exc:
        raise ShardError(f"shard {root}: cannot read its tasks table in meta/: {exc}") from None
    if sorted(by_index) != list(range(len(by_index))):
        raise ShardError(f"shard {root}: task indices are not 0..{len(by_index) - 1}")
    return [by_index[i] for i in range(len(by_index))]


def _load(root: Path) -> Shard:
    d = _read_json(root / MANIFEST_NAME, root)
    version = d.get("codebase_version") if isinstance(d, dict) else None
    if version not in CODEBASE_VERSIONS:
        raise ShardError(f"shard {root}: {MANIFEST_NAME} has codebase_version {version!r}, expected one of "
                         f"{CODEBASE_VERSIONS}")  # fmt: skip
    try:
        manifest = Manifest.load(root, str(version))
    except (ValueError, KeyError, TypeError) as exc:
        raise ShardError(f"shard {root}: cannot read {MANIFEST_NAME}: {exc}") from None
    if PACKED_SETTING in manifest.settings:
        raise ShardError(f"shard {root}: is itself a packed dataset; pack from the shards it was made of")
    if not manifest.entries:
        raise ShardError(f"shard {root}: holds no episode")
    info = _read_json(root / "meta" / "info.json", root)
    if info.get("total_episodes") != len(manifest.entries):
        raise ShardError(f"shard {root}: meta/info.json counts {info.get('total_episodes')} episodes, "
                         f"{MANIFEST_NAME} {len(manifest.entries)}")  # fmt: skip
    layout = DatasetLayout(version, int(manifest.settings.get("export", {}).get("chunks_size", DEFAULT_CHUNK_SIZE)))
    records = [_read_json(root / layout.record_path(e.episode_index), root) for e in manifest.entries]
    for e, r in zip(manifest.entries, records, strict=True):
        if r.get("episode_index") != e.episode_index or r.get("length") != e.n_frames:
            raise ShardError(f"shard {root}: {layout.record_path(e.episode_index)} does not match episode "
                             f"{e.episode_index} of {MANIFEST_NAME}")  # fmt: skip
    return Shard(root, manifest, info, _read_tasks(root, str(version)), records)


def _differences(a: Any, b: Any, prefix: str) -> list[str]:
    """The keys (``prefix/key/...``) under which ``a`` and ``b`` differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in [*a, *(k for k in b if k not in a)]:
            out += _differences(a.get(k), b.get(k), f"{prefix}/{k}")
        return out
    return [] if a == b else [f"{prefix} ({a!r} vs {b!r})"]


def load_shards(roots: Sequence[Path]) -> list[Shard]:
    """Read every shard and check that each is mergeable with the first (ShardError naming the shard and what
    differs)."""
    if not roots:
        raise ShardError("no shards to pack")
    shards: list[Shard] = []
    for root in roots:
        shard = _load(Path(root))
        if shards:
            first = shards[0]
            what = [
                *_differences(first.version, shard.version, "codebase_version"),
                *_differences(first.info.get("fps"), shard.info.get("fps"), "fps"),
                *_differences(first.features, shard.features, "features"),
                *_differences(first.export_settings, shard.export_settings, "export settings"),
            ]
            if what:
                shown = "; ".join(what[:3]) + ("; ..." if len(what) > 3 else "")
                raise ShardError(f"shard {shard.root} cannot be merged with {first.root}: it differs in {shown}")
        shards.append(shard)
    return shards
