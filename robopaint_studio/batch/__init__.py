"""A whole collection on a cluster: check, retarget and export thousands of episodes with Ray
(``robopaint-studio batch``).
Each episode is exported into its own shard and the shards packed into ``OUT/lerobot`` by
:mod:`robopaint_studio.export.shard_export`, the path ``export`` takes too.

The parts: :mod:`.driver` (:func:`run_batch`: plan, submit, collect, pack), :mod:`.task` (one episode, one Ray
task, running the commands' own per-episode code), :mod:`.cluster` (Ray started or joined; what a task asks
for), :mod:`.view_tasks` (an episode's views as sub-tasks), :mod:`.manifest` (the driver's resumable record),
:mod:`.outcome` and :mod:`.report` (per episode and per run).
"""

from __future__ import annotations

from .cluster import MAX_RETRIES, TASK_CPUS, BatchClusterError, RayCluster, task_resources, view_resources
from .driver import STEPS, BatchError, BatchFormat, run_batch
from .manifest import BatchManifest, BatchManifestError
from .outcome import DONE, FAILED, EpisodeOutcome
from .report import REPORT_NAME, BatchCounts, BatchReport
from .task import EpisodeJob, run_episode
from .view_tasks import RayViewExecutor

__all__ = [
    "DONE",
    "FAILED",
    "MAX_RETRIES",
    "REPORT_NAME",
    "STEPS",
    "TASK_CPUS",
    "BatchClusterError",
    "BatchCounts",
    "BatchError",
    "BatchFormat",
    "BatchManifest",
    "BatchManifestError",
    "BatchReport",
    "EpisodeJob",
    "EpisodeOutcome",
    "RayCluster",
    "RayViewExecutor",
    "run_batch",
    "run_episode",
    "task_resources",
    "view_resources",
]
