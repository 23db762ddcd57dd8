"""Where an export's episodes write their LeRobot output (``export`` and a ``batch``'s Ray tasks alike): one
one-episode dataset (a *shard*) per episode under ``OUT/.batch/shards/<name>-<exporthash>/``, built under a
temporary name beside it and committed by renaming the folder, so a retry or a re-run finds either nothing or a
complete shard: a committed shard is returned as it is, a partial one (its process died) is removed. Paths are
under OUT only: on a cluster that is a shared filesystem, and nothing assumes a worker sees the driver's temporary
folder. The shards are kept after the pack (:mod:`.shard_export`), so a re-run or a larger collection does not
recompute an episode already exported with the same export hash."""

from __future__ import annotations

import os
import shutil
import uuid
from pathlib import Path

__all__ = [
    "BATCH_DIR",
    "attempts_file",
    "batch_dir",
    "commit_shard",
    "committed_shard",
    "flat_name",
    "new_shard_folder",
    "remove_partial_shards",
    "shard_name",
    "shards_dir",
]

#: the export's and batch's own state (shards, manifest, attempts), under OUT
BATCH_DIR = ".batch"
_PARTIAL = ".partial-"


def batch_dir(out: Path) -> Path:
    """``OUT/.batch``: the manifest, the shards, the attempts."""
    return Path(out) / BATCH_DIR


def shards_dir(out: Path) -> Path:
    return batch_dir(out) / "shards"


def flat_name(episode: str) -> str:
    """The episode's key (``sub/episode_000001.hdf5``) as one file name: ``sub--episode_000001``."""
    stem = episode.removesuffix(".hdf5").removesuffix(".h5")
    return stem.replace("/", "--")


def shard_name(episode: str, export_hash: str) -> str:
    """``<stem>-<exporthash>``: another export hash (parameters, views, size...) is another shard."""
    return f"{flat_name(episode)}-{export_hash}"


def attempts_file(out: Path, episode: str) -> Path:
    """``OUT/.batch/attempts/<stem>.pids``: each try of the episode's task appends its process id (and host)."""
    return batch_dir(out) / "attempts" / f"{flat_name(episode)}.pids"


def committed_shard(out: Path, name: str) -> Path | None:
    """The committed shard ``name`` (complete: only a rename puts it there), None when there is none."""
    path = shards_dir(out) / name
    return path if path.is_dir() else None


def remove_partial_shards(out: Path, name: str) -> list[Path]:
    """Remove the partial shards of ``name`` that earlier tries left (their task died before committing)."""
    base = shards_dir(out)
    gone = sorted(base.glob(f"{_PARTIAL}{name}.*")) if base.is_dir() else []
    for path in gone:
        shutil.rmtree(path, ignore_errors=True)
    return gone


def new_shard_folder(out: Path, name: str) -> Path:
    """A fresh (empty, created) temporary folder to build shard ``name`` in (unique to this try)."""
    path = shards_dir(out) / f"{_PARTIAL}{name}.{uuid.uuid4().hex[:12]}"
    path.mkdir(parents=True)
    return path


def commit_shard(partial: Path, out: Path, name: str) -> Path:
    """Move the complete shard built in ``partial`` to its name; a shard already committed there (another try
    got there first) is kept and ``partial`` removed."""
    final = shards_dir(out) / name
    try:
        os.rename(partial, final)  # atomic on one filesystem; refused when ``final`` exists and is not empty
    except OSError:
        if not final.is_dir():
            raise
        shutil.rmtree(partial, ignore_errors=True)
    return final
