"""The batch's aggregate step: its episodes' one-episode shards merged into ``OUT/lerobot`` by the LeRobot
writer's :func:`~robopaint_studio.export.lerobot.pack.pack_datasets` (v3.0 file packing; the shards in the order
given, which the driver sorts by source path; the dataset replaced atomically)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ..export.lerobot import PackReport, pack_datasets

__all__ = ["pack_shards"]


def pack_shards(*, shards: Sequence[Path], out: Path, data_files_size_in_mb: float = 100,
                video_files_size_in_mb: float = 200) -> PackReport:  # fmt: skip
    """Merge ``shards`` (LeRobotWriter dataset roots, in episode order) into the dataset ``out``."""
    return pack_datasets(shards=list(shards), out=out, data_files_size_in_mb=data_files_size_in_mb,
                         video_files_size_in_mb=video_files_size_in_mb)  # fmt: skip
