"""The one LeRobot export path: each episode into a one-episode shard (:func:`export_episode_shard`), then every
committed shard, in sorted source order, packed into ``OUT/lerobot`` (:func:`pack_episode_shards`).

``robopaint-studio export`` (:func:`~.run.export_episodes`, the GUI's export too) and a ``batch``'s Ray task
(:mod:`robopaint_studio.batch.task`) both call it, so both give the same dataset from the same folder and
options. A shard is written into a partial folder and committed by one rename (:mod:`.episode_shards`); its name
carries the export hash (parameters, views, size, fit, arm, fps, codebase version), so a re-run finds it
committed and skips the episode, and another export hash is another shard. The pack replaces ``OUT/lerobot``
as a whole (:func:`~.lerobot.pack_datasets`): a run killed at any point leaves the previous dataset (or none),
never a partial one.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable, Mapping
from concurrent.futures import Executor
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from ..episode import open_episode
from ..render.splat_plate import scene_identity
from ..review.state import StateDir
from ..splat import find_splat_scene
from .episode import nominal_fps
from .episode_shards import (
    commit_shard,
    committed_shard,
    new_shard_folder,
    remove_partial_shards,
    shard_name,
    shards_dir,
)
from .episode_task import EpisodeExportOptions, Progress, check_rate, export_episode
from .lerobot import LeRobotWriter, PackReport, Version, pack_datasets
from .manifest import Manifest
from .occlusion import occlusion_warnings
from .plan import PlannedEpisode

__all__ = ["ShardExportResult", "export_episode_shard", "pack_episode_shards", "shard_content"]


@dataclass(frozen=True)
class ShardExportResult:
    """What :func:`export_episode_shard` did: ``state`` "exported" or "skipped" (all there already), the
    episode's source ``frames``, and ``shard``: its shard's name under ``shards_dir(out)`` (None without LeRobot)."""

    state: str
    frames: int
    shard: str | None = None


def shard_content(planned: PlannedEpisode, options: EpisodeExportOptions, *, file: Path) -> dict[str, object]:
    """What else decides the shard's content of the episode ``file`` (the writer's ``content``, in its export
    hash): views, size, fit, arm, and, where they can change the painting, the background asked for and the splat
    scene's identity (its splat's content and ``S_world_splat``: a re-aligned or re-captured room re-exports).
    Left out when they cannot (no splat scene, the default background), so that the shards of rooms without one
    keep their hash."""
    content: dict[str, object] = {"views": list(planned.views), "size": options.size, "fit": options.fit,
                                  "arm": options.arm}  # fmt: skip
    if options.background != "auto":
        content["background"] = options.background
    scene = None if options.background in ("clean_plate", "rgbd") else find_splat_scene(file)
    if scene is not None:
        content["splat_scene"] = scene_identity(scene)
    return content


def export_episode_shard(
    *,
    file: Path,
    planned: PlannedEpisode,
    state: StateDir | None,
    out: Path,
    options: EpisodeExportOptions,
    lerobot_version: Version = "v3.0",
    lerobot: bool,
    df2r: Path | None,
    plate_pool: Callable[[int], Executor] | None,
    warnings: list[str],
    progress: Progress | None = None,
) -> ShardExportResult:
    """Export ``file`` as ``planned`` with :func:`~.episode_task.export_episode`: with ``lerobot``, into its own
    one-episode shard of ``lerobot_version`` under ``out`` (committed by rename; one committed already with the
    same export hash is kept and its occlusion warnings reported again), and/or the DF-2R file into ``df2r``.
    Raises what ``export_episode`` raises; a failed episode leaves no shard."""
    if planned.params is None:
        raise ValueError(f"{file}: refused: {planned.refused}")
    with open_episode(file) as episode:
        rate = nominal_fps(float(episode.fps))
        frames = int(episode.n_frames)
    check_rate(options, rate)

    def episode_export(writer: LeRobotWriter | None) -> str:
        return export_episode(file=file, planned=planned, state=state, options=options,
                              lerobot=None if writer is None else (lambda _rate: writer), df2r=df2r,
                              plate_pool=plate_pool, warnings=warnings, progress=progress).state  # fmt: skip

    if not lerobot:
        return ShardExportResult(episode_export(None), frames)

    def shard_writer(root: Path) -> LeRobotWriter:
        return LeRobotWriter(root, fps=rate, codebase_version=lerobot_version,
                             content=shard_content(planned, options, file=file))  # fmt: skip

    # the export hash is the writer's (its settings with the parameters): asked of one in a local, empty folder
    with tempfile.TemporaryDirectory(prefix="robopaint-shard-probe-") as probe:
        hashed = shard_writer(Path(probe)).export_hash(planned.params.hash())
    name = shard_name(planned.path, hashed)
    remove_partial_shards(out, name)
    kept = committed_shard(out, name)
    if kept is not None:
        # exported before (an earlier run, or another try): its warnings as measured when it was written
        for entry in Manifest.load(kept, lerobot_version).entries:
            warnings += occlusion_warnings(entry.occlusion) if entry.occlusion else []
        state_now = "skipped" if df2r is None else episode_export(None)
        return ShardExportResult(state_now, frames, name)
    with ExitStack() as stack:
        partial = new_shard_folder(out, name)
        stack.callback(shutil.rmtree, partial, ignore_errors=True)  # gone once committed; a failure leaves none
        state_now = episode_export(shard_writer(partial))
        commit_shard(partial, out, name)
    return ShardExportResult(state_now, frames, name)


def pack_episode_shards(*, out: Path, shards: Mapping[str, str], data_files_size_in_mb: float = 100,
                        video_files_size_in_mb: float = 200) -> PackReport:  # fmt: skip
    """Pack the committed ``shards`` (episode key, its path under the folder -> shard name under
    ``shards_dir(out)``), sorted by episode key, into ``out/lerobot`` (replaced atomically), so the dataset does
    not depend on the order the episodes were exported in."""
    roots = [shards_dir(out) / shards[key] for key in sorted(shards)]
    return pack_datasets(shards=roots, out=Path(out) / "lerobot", data_files_size_in_mb=data_files_size_in_mb,
                         video_files_size_in_mb=video_files_size_in_mb)  # fmt: skip
