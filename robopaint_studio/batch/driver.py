"""A whole collection on Ray: :func:`run_batch` (``robopaint-studio batch PATH -o OUT``).

The driver plans (the export's :func:`~robopaint_studio.export.plan.plan_export`: which episodes, parameters and
views), submits one task per episode (:mod:`.task`: CPUs and memory asked for, retried when its worker dies),
at most as many at once as there are workers (so its memory does not grow with the collection), and takes their
results as they come: each is put in the review store (only the driver writes it) and in the batch manifest
(:mod:`.manifest`, atomically) before the next. At the end the episodes' shards, in sorted source order, are
packed into ``OUT/lerobot`` (:func:`~robopaint_studio.export.shard_export.pack_episode_shards`, as
``export`` does), so the dataset does not depend on which worker finished first,
and the run report is written (:mod:`.report`). A re-run of the same batch skips the episodes its manifest has
done and ends with the same dataset.
"""

from __future__ import annotations

import getpass
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal

import ray
from ray.exceptions import RayError

from ..errors import RobopaintError
from ..export.episode import Fit, check_fit
from ..export.episode_shards import attempts_file
from ..export.episode_task import EpisodeExportOptions
from ..export.plan import ParamsSource, PlannedEpisode, plan_export
from ..export.shard_export import pack_episode_shards
from ..render.background_choice import BackgroundChoice
from ..review.state import StateDir
from ..review.store import open_store
from ..triage import store_check
from ..triage.episode_check import CheckOptions
from .cluster import MAX_RETRIES, connect, ray_map, task_resources
from .manifest import BatchManifest
from .outcome import FAILED, EpisodeOutcome
from .report import BatchCounts, BatchReport
from .task import EpisodeJob, run_episode

__all__ = ["STEPS", "BatchError", "BatchFormat", "run_batch"]

#: the steps of a batch, in the order they run per episode
STEPS: tuple[str, ...] = ("check", "retarget", "export")
BatchFormat = Literal["lerobot", "df2r", "both"]


class BatchError(RobopaintError, ValueError):
    """A batch that cannot run as asked (unknown step, format or status); the message says what was expected."""


def run_batch(
    *,
    path: str | Path,
    out: str | Path,
    steps: Sequence[str] = STEPS,
    format: BatchFormat = "lerobot",
    status: str = "approved",
    address: str | None = None,
    workers: int | None = None,
    dashboard: bool = False,
    views: Sequence[str] = (),
    view_tasks: bool = False,
    size: int = 224,
    fit: Fit = "pad",
    background: BackgroundChoice = "auto",
    arm: str = "ur5",
    params: ParamsSource = "approved",
    state: StateDir | None = None,
    user: str | None = None,
    data_files_size_in_mb: float = 100,
    video_files_size_in_mb: float = 200,
    progress: Callable[[BatchCounts], object] | None = None,
    on_result: Callable[[EpisodeOutcome], object] | None = None,
) -> BatchReport:
    """Run ``steps`` (of :data:`STEPS`) on every episode of ``path`` (a folder, or one episode) whose review
    status is ``status`` ("any": all), one Ray task each, into ``out`` (on a cluster: a path every node sees).

    ``check``: the triage of ``robopaint-studio check`` (its numbers into the review store); ``retarget``: the
    retargeting with the parameters each episode was approved with (``params``), which without ``export`` writes
    the DF-2R files (``OUT/df2r``); ``export``: the outputs of ``format`` (``OUT/lerobot``, v3.0, packed into
    files of up to ``data_files_size_in_mb`` / ``video_files_size_in_mb``; ``OUT/df2r``) from one retargeting.
    ``address``: a Ray cluster to join ("auto", or "HOST:PORT"), None: a local Ray with ``workers`` CPUs
    (default: this machine's; the dashboard with ``dashboard``). ``workers``: at most this many episodes at once
    (default: every CPU of the cluster). ``views`` / ``size`` / ``fit`` / ``background`` / ``arm``: as
    ``export``'s;
    ``view_tasks``: the views painted as Ray sub-tasks (:mod:`.view_tasks`), not one after the other.
    ``progress(counts)`` after each change; ``on_result(outcome)`` per finished episode. A bad episode fails
    alone (its error in the report)."""
    wanted = _check_steps(steps)
    if format not in ("lerobot", "df2r", "both"):
        raise BatchError(f"format must be lerobot, df2r or both, not {format!r}")
    if status not in ("approved", "any"):
        raise BatchError(f"status must be 'approved' or 'any', not {status!r}")
    if workers is not None and workers < 1:
        raise BatchError(f"workers must be at least 1, not {workers}")
    check_fit(fit)
    t0 = time.perf_counter()
    out = Path(out).expanduser().resolve()
    with connect(address=address, workers=workers, dashboard=dashboard) as cluster:
        # the plan's per-file work (describing the files, reading their views) as Ray tasks: it spreads over the
        # cluster as the episodes do, so a big collection is not planned file by file here
        t_plan = time.perf_counter()
        plan = plan_export(path, status=None if status == "any" else status, views=views, params=params, state=state,
                           map_files=ray_map)  # fmt: skip
        plan_seconds = time.perf_counter() - t_plan
        folder_state = plan.state if plan.state is not None else StateDir(plan.folder)
        lerobot = "export" in wanted and format in ("lerobot", "both")
        df2r = ("export" in wanted and format in ("df2r", "both")) or ("retarget" in wanted and "export" not in wanted)
        export_options = EpisodeExportOptions(size=size, fit=fit, arm=str(arm), background=background)
        check_options = CheckOptions(arm=str(arm))
        settings = {"steps": list(wanted), "format": format, "status": status, "views": list(views), "size": size,
                    "fit": fit, "background": background, "arm": str(arm), "params": params,
                    "folder": str(plan.folder)}  # fmt: skip
        manifest = BatchManifest.open(out, settings)
        report = BatchReport(folder=plan.folder, out=out, steps=wanted, lerobot=out / "lerobot" if lerobot else None,
                             df2r=out / "df2r" if df2r else None, plan_seconds=plan_seconds)  # fmt: skip
        jobs: list[EpisodeJob] = []
        for planned in sorted(plan.episodes, key=lambda e: e.path):
            kept = manifest.done(planned.path)
            if kept is not None:
                report.episodes[planned.path] = kept
                report.resumed += 1
            elif planned.error is not None or (planned.refused is not None and wanted != ("check",)):
                why = planned.refused if planned.error is not None else f"refused: {planned.refused}"
                report.episodes[planned.path] = manifest_failure(manifest, planned, str(why))
            else:
                jobs.append(EpisodeJob(file=plan.folder / planned.path, planned=planned, state=folder_state, out=out,
                                       check="check" in wanted, lerobot=lerobot, df2r=df2r,
                                       export_options=export_options, check_options=check_options,
                                       view_tasks=view_tasks))  # fmt: skip
        report.cluster = {"cpus": cluster.cpus, "nodes": cluster.nodes, "dashboard": cluster.dashboard}
        limit = min(workers or cluster.cpus, cluster.cpus) if address is None else (workers or cluster.cpus)
        store = open_store(folder_state) if "check" in wanted else None
        try:
            _run_jobs(jobs, report, manifest, limit=max(1, limit), user=user or getpass.getuser(),
                      store=store, check_options=check_options, progress=progress, on_result=on_result)  # fmt: skip
        finally:
            manifest.save()  # what the last second's results left unwritten
            if store is not None:
                store.close()
    report.episodes = {k: report.episodes[k] for k in sorted(report.episodes)}
    if lerobot:
        shards = {key: o.shard for key, o in report.episodes.items() if o.ok and o.shard is not None}
        if shards:
            packed = pack_episode_shards(out=out, shards=shards, data_files_size_in_mb=data_files_size_in_mb,
                                         video_files_size_in_mb=video_files_size_in_mb)  # fmt: skip
            report.pack = {"episodes": packed.episodes, "frames": packed.frames, "data_files": packed.data_files,
                           "video_files": packed.video_files, "seconds": packed.seconds}  # fmt: skip
    report.seconds = time.perf_counter() - t0
    report.write()
    return report


def manifest_failure(manifest: BatchManifest, planned: PlannedEpisode, why: str) -> EpisodeOutcome:
    """The outcome of an episode refused before any task (unreadable, unknown parameters), recorded."""
    outcome = EpisodeOutcome(episode=planned.path, status=FAILED, error=why, attempts=0)
    manifest.record(outcome)
    return outcome


def _check_steps(steps: Sequence[str]) -> tuple[str, ...]:
    unknown = [s for s in steps if s not in STEPS]
    if unknown or not steps:
        raise BatchError(f"steps must be some of {', '.join(STEPS)}, not {', '.join(steps) or 'none'}")
    return tuple(s for s in STEPS if s in steps)


def _run_jobs(jobs: list[EpisodeJob], report: BatchReport, manifest: BatchManifest, *,
              limit: int, user: str, store: Any, check_options: CheckOptions,
              progress: Callable[[BatchCounts], object] | None,
              on_result: Callable[[EpisodeOutcome], object] | None) -> None:  # fmt: skip
    """Submit ``jobs`` (at most ``limit`` in flight), take each result as it comes: store, manifest, report."""
    cpu0 = time.process_time()
    task = ray.remote(run_episode)
    pending = list(reversed(jobs))
    in_flight: dict[Any, tuple[EpisodeJob, float]] = {}
    t0 = time.perf_counter()

    def counts() -> BatchCounts:
        done = [o for o in report.episodes.values()]
        return BatchCounts(total=len(report.episodes) + len(pending) + len(in_flight),
                           done=sum(1 for o in done if o.ok), failed=sum(1 for o in done if not o.ok),
                           running=len(in_flight), frames=sum(o.frames for o in done if o.ok),
                           seconds=time.perf_counter() - t0)  # fmt: skip

    while pending or in_flight:
        while pending and len(in_flight) < limit:
            job = pending.pop()
            attempts_file(job.out, job.planned.path).unlink(missing_ok=True)  # this run's tries only
            asks = task_resources(frames=job.planned.frames, views=len(job.planned.views) or 1,
                                  size=job.export_options.size)  # fmt: skip
            ref = task.options(**asks, max_retries=MAX_RETRIES, retry_exceptions=False).remote(job)
            in_flight[ref] = (job, time.perf_counter())
        if progress is not None:
            progress(counts())
        ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=1.0)
        for ref in ready:
            job, submitted = in_flight.pop(ref)
            outcome = _result(ref, job)
            outcome.wall_seconds = time.perf_counter() - submitted
            outcome.attempts = _tries(job)
            if outcome.check is not None and store is not None and not store.read_only:
                try:
                    store_check(store, outcome.check, user=user, options=check_options)
                except (RobopaintError, ValueError) as exc:  # the report still has it
                    outcome.warnings.append(f"check not saved in the review store: {exc}")
            manifest.record(outcome)
            report.episodes[outcome.episode] = outcome
            if on_result is not None:
                on_result(outcome)
    if progress is not None:
        progress(counts())
    report.driver_cpu_seconds = time.process_time() - cpu0


def _result(ref: Any, job: EpisodeJob) -> EpisodeOutcome:
    """The task's outcome, or a failed one when Ray gave up on it (its worker died more than its retries)."""
    try:
        outcome = ray.get(ref)
    except RayError as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        return EpisodeOutcome(episode=job.planned.path, status=FAILED,
                              error=f"{job.file}: the task failed after {MAX_RETRIES + 1} tries: "
                                    f"{type(exc).__name__}: {first}")  # fmt: skip
    assert isinstance(outcome, EpisodeOutcome)
    return outcome


def _tries(job: EpisodeJob) -> int:
    try:
        return max(1, len(attempts_file(job.out, job.planned.path).read_text(encoding="utf-8").splitlines()))
    except OSError:
        return 1
