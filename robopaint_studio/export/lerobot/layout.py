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
    "EpisodePlacement",
    "Version",
    "VideoSpan",
    "check_codebase_version",
    "next_chunk_file",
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


def next_chunk_file(chunk_index: int, file_index: int, chunks_size: int) -> tuple[int, int]:
    """The v3.0 file after ``(chunk_index, file_index)``: the next file in the chunk, or the first file of the
    next chunk once a chunk holds ``chunks_size`` files (LeRobot's ``update_chunk_file_indices``)."""
    if file_index == chunks_size - 1:
        return chunk_index + 1, 0
    return chunk_index, file_index + 1


@dataclass(frozen=True)
class VideoSpan:
    """Where one episode's frames of one video key are: a v3.0 video file and the time span in it."""

    #: the file's chunk-XXX
    chunk_index: int
    #: the file's file-YYY
    file_index: int
    #: s, the presentation time of the episode's first frame in the file
    from_timestamp: float
    #: s, ``from_timestamp`` + length / fps (the end of its last frame)
    to_timestamp: float


@dataclass(frozen=True)
class EpisodePlacement:
    """Where one episode lives in a v3.0 dataset: its data file and, per video key, its video span."""

    #: (chunk_index, file_index) of its data file
    data: tuple[int, int]
    #: {video key: its span}
    videos: dict[str, VideoSpan]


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

    def own_files_placement(self, episode_index: int, length: int, *, fps: float,
                            video_keys: list[str]) -> EpisodePlacement:  # fmt: skip
        """Where an episode that has files of its own is (what :class:`~.writer.LeRobotWriter` writes)."""
        c, f = divmod(episode_index, self.chunks_size)
        return EpisodePlacement((c, f), {k: VideoSpan(c, f, 0.0, length / fps) for k in video_keys})

    def episode_of(self, rel: str) -> int | None:
        """The episode index of a data or video file's relative path, None for any other path."""
        if self.version == "v3.0":
            m = re.search(r"chunk-(\d+)/file-(\d+)\.(parquet|mp4)$", rel)
            return None if m is None else int(m.group(1)) * self.chunks_size + int(m.group(2))
        m = re.search(r"episode_(\d+)\.(parquet|mp4)$", rel)
        return None if m is None else int(m.group(1))
