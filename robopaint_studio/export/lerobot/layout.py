"""Where a LeRobot dataset's files go, v3.0 and v2.1: the path templates, the chunking, and the episode a file
belongs to.

v3.0 packs episodes into files by size; it also allows one episode per file, which is what this writer does:
episode ``e`` lives in ``chunk = e // chunks_size``, ``file = e % chunks_size`` (LeRobot's own
``update_chunk_file_indices`` sequence). v2.1 has one file per episode by design, in ``chunk = e // chunks_size``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

__all__ = [
    "CODEBASE_VERSIONS",
    "DATA_FILES_SIZE_IN_MB",
    "DEFAULT_CHUNK_SIZE",
    "PATHS",
    "VIDEO_FILES_SIZE_IN_MB",
    "DatasetLayout",
    "Version",
    "check_codebase_version",
]

Version = Literal["v3.0", "v2.1"]
CODEBASE_VERSIONS: tuple[Version, ...] = ("v3.0", "v2.1")
DEFAULT_CHUNK_SIZE = 1000
DATA_FILES_SIZE_IN_MB = 100
VIDEO_FILES_SIZE_IN_MB = 200
PATHS: dict[str, dict[str, str]] = {
    "v3.0": {
        "data": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4",
    },
    "v2.1": {
        "data": "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet",
        "video": "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4",
    },
}


def check_codebase_version(version: str) -> Version:
    """``version`` when it is one of :data:`CODEBASE_VERSIONS`; else ValueError naming them."""
    if version not in CODEBASE_VERSIONS:
        raise ValueError(f"codebase_version must be one of {CODEBASE_VERSIONS}, not {version!r}")
    return version


@dataclass(frozen=True)
class DatasetLayout:
    """The file paths (relative to the dataset root) of a dataset of ``version`` with ``chunks_size``."""

    version: Version
    chunks_size: int = DEFAULT_CHUNK_SIZE

    def data_path(self, episode_index: int) -> str:
        """Relative path of an episode's parquet file."""
        c, f = divmod(episode_index, self.chunks_size)
        return PATHS[self.version]["data"].format(
            chunk_index=c, file_index=f, episode_chunk=c, episode_index=episode_index
        )

    def video_path(self, episode_index: int, video_key: str) -> str:
        """Relative path of an episode's MP4 for ``video_key`` (``observation.images.<view>``)."""
        c, f = divmod(episode_index, self.chunks_size)
        return PATHS[self.version]["video"].format(
            chunk_index=c, file_index=f, episode_chunk=c, episode_index=episode_index, video_key=video_key
        )

    @staticmethod
    def record_path(episode_index: int) -> str:
        """Relative path of this exporter's record of an episode (its tasks, length and statistics)."""
        return f".export/episodes/episode_{episode_index:06d}.json"

    @staticmethod
    def record_index(rel: str) -> int | None:
        """The episode index of a :meth:`record_path`, None for any other path."""
        m = re.search(r"episode_(\d+)\.json$", rel)
        return None if m is None else int(m.group(1))

    def episode_of(self, rel: str) -> int | None:
        """The episode index of a data or video file's relative path, None for any other path."""
        if self.version == "v3.0":
            m = re.search(r"chunk-(\d+)/file-(\d+)\.(parquet|mp4)$", rel)
            return None if m is None else int(m.group(1)) * self.chunks_size + int(m.group(2))
        m = re.search(r"episode_(\d+)\.(parquet|mp4)$", rel)
        return None if m is None else int(m.group(1))
