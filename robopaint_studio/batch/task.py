"""One episode of a batch, as one Ray task: :func:`run_episode` (its job: :class:`EpisodeJob`).

The task runs the same per-episode code as the commands: the check step is ``check``'s
:func:`~robopaint_studio.triage.episode_check.check_episode`, the retarget / export steps ``export``'s
:func:`~robopaint_studio.export.shard_export.export_episode_shard` (a one-episode LeRobot shard committed under
``OUT/.batch/shards``; the DF-2R file renamed into ``OUT/df2r``, atomically, as the export always writes it). The
views are painted inside the task, one after the other: a task keeps to the one CPU it asked for
(:func:`~robopaint_studio.cpus.keep_to_cpus`). A bad episode is an outcome with
its error, never an exception: only a worker that dies (killed, out of memory) fails the task, which Ray then
retries. The review store is not touched here: the check comes back as a value and the driver stores it.
"""

from __future__ import annotations

import os
import resource
import socket
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import ray

from ..cpus import keep_to_cpus
from ..errors import RobopaintError
from ..export.episode_shards import attempts_file
from ..export.episode_task import EpisodeExportOptions
from ..export.plan import PlannedEpisode
from ..export.shard_export import export_episode_shard
from ..retarget.pipeline import df2r_path_for
from ..review.state import StateDir
from ..triage.episode_check import CheckOptions, check_episode, peak_rss_mb
from .cluster import TASK_CPUS
from .outcome import DONE, FAILED, EpisodeOutcome
from .view_tasks import RayViewExecutor

__all__ = ["EpisodeJob", "run_episode"]


@dataclass(frozen=True)
class EpisodeJob:
    """Everything a task needs for one episode (picklable: it travels to the worker)."""

    #: the episode file (absolute; on a cluster, on the shared filesystem)
    file: Path
    #: the export plan's entry (review, parameters, views); its ``path`` is the store key
    planned: PlannedEpisode
    #: the folder's review state (sidecars are read from it)
    state: StateDir
    #: the batch's output folder (shared filesystem)
    out: Path
    #: run the check step
    check: bool
    #: write the LeRobot shard
    lerobot: bool
    #: write the DF-2R file into ``OUT/df2r``
    df2r: bool
    export_options: EpisodeExportOptions
    check_options: CheckOptions
    #: paint the views as Ray sub-tasks (:mod:`.view_tasks`), not one after the other in this task
    view_tasks: bool = False


def run_episode(job: EpisodeJob) -> EpisodeOutcome:
    """Run ``job``'s steps; the outcome says what was done or why it failed (never raises for a bad episode)."""
    t0, cpu0 = time.perf_counter(), _cpu_seconds()
    # the task holds the CPUs it asked Ray for, no more: the video threads, OpenCV's and Mesa's keep to them
    keep_to_cpus(TASK_CPUS)
    key = job.planned.path
    tries = attempts_file(job.out, key)
    tries.parent.mkdir(parents=True, exist_ok=True)
    with tries.open("a", encoding="utf-8") as f:  # one line per try: the driver counts them
        f.write(f"{os.getpid()} {socket.gethostname()}\n")
    outcome = EpisodeOutcome(episode=key, status=DONE, node=_node())
    try:
        if job.check:
            outcome.check = check_episode(job.file, key=key, state=job.state, options=job.check_options,
                                          status=job.planned.status)  # fmt: skip
            outcome.frames = outcome.check.frames
            if outcome.check.error is not None:
                raise _StepFailed(f"check: {outcome.check.error}")
        if job.lerobot or job.df2r:
            if job.planned.refused is not None:
                raise _StepFailed(job.planned.refused if job.planned.error else f"refused: {job.planned.refused}")
            _export(job, outcome)
    except _StepFailed as exc:
        outcome.status, outcome.error = FAILED, str(exc)
    except Exception as exc:  # noqa: BLE001 - one bad episode fails alone, with its error in the report
        outcome.status = FAILED
        message = str(exc) or type(exc).__name__
        outcome.error = message if isinstance(exc, RobopaintError | OSError) else f"{type(exc).__name__}: {message}"
        if not isinstance(exc, RobopaintError | OSError | ValueError):
            outcome.warnings.append(traceback.format_exc(limit=8))
    outcome.seconds = time.perf_counter() - t0
    outcome.cpu_seconds = _cpu_seconds() - cpu0
    outcome.worker_peak_rss_mb = peak_rss_mb()
    return outcome


def _cpu_seconds() -> float:
    """s, CPU time of this process's threads and of its waited-for children, user and system."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _node() -> str:
    """The Ray node running this task (its id), else this host's name (the task run outside Ray)."""
    if ray.is_initialized():
        return str(ray.get_runtime_context().get_node_id())
    return socket.gethostname()


class _StepFailed(Exception):
    """A step reported its own failure (its message is the whole error)."""


def _export(job: EpisodeJob, outcome: EpisodeOutcome) -> None:
    """The retarget / export steps: the LeRobot shard committed (or found committed) and the DF-2R file. The
    views' clean plates are made as each is painted, not in a thread beside the retargeting: a task keeps to its
    one CPU, so that Ray's placement holds (two tasks on a node's two CPUs, not two and a half). With
    ``view_tasks`` the plates and views are Ray sub-tasks of a CPU each instead."""
    views = RayViewExecutor(size=job.export_options.size) if job.view_tasks else None
    df2r = job.out / "df2r" if job.df2r else None
    if df2r is not None:
        df2r.mkdir(parents=True, exist_ok=True)
    result = export_episode_shard(file=job.file, planned=job.planned, state=job.state, out=job.out,
                                  options=job.export_options, lerobot=job.lerobot, df2r=df2r,
                                  plate_pool=None if views is None else (lambda _n: views),
                                  warnings=outcome.warnings)  # fmt: skip
    outcome.frames, outcome.shard, outcome.export = result.frames, result.shard, result.state
    if df2r is not None:
        outcome.df2r = f"df2r/{df2r_path_for(job.file).name}"
