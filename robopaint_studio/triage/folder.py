"""Check every episode of a folder (or one file) in parallel worker processes: :func:`check_folder`.

The episodes are those the episode browser lists (:func:`~robopaint_studio.episode.catalog.scan_folder`: every
``*.hdf5`` / ``*.h5`` under the folder, hidden folders skipped; a file that cannot be opened is a row with its
error, not sent to a worker), optionally only those of some review statuses. Each worker is a spawned process
(never forked: the caller may hold threads, GL contexts and the review store's connection) that opens its
episode itself; :data:`EPISODES_PER_WORKER` episodes at most per worker process, so a slow leak cannot grow one
past its memory budget; a worker that dies (killed, out of memory) costs the episodes it took down with the pool
one more try each, alone. Results are put in the review store by this process as they come (one transaction
each: the store's one connection per process), so a stopped run keeps every check it finished.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

from ..episode.catalog import scan_folder
from ..errors import RobopaintError
from ..review import STATUSES, ReviewStore, StateDir
from .episode_check import CheckOptions, check_episode, peak_rss_mb
from .records import EpisodeCheck
from .reuse import check_details, reusable_check

__all__ = ["EPISODES_PER_WORKER", "FolderCheck", "TriageInputError", "check_folder", "store_check"]

#: a worker process is replaced after this many episodes (bounds any slow growth of its memory)
EPISODES_PER_WORKER = 25

#: ``progress(stage, done, total)``
Progress = Callable[[str, int, int], object]


class TriageInputError(RobopaintError, ValueError):
    """What to check cannot be checked (no such path, an unknown status); the message says what was expected."""


@dataclass
class FolderCheck:
    """A folder checked: ``folder`` (absolute), ``checks`` (one per episode, sorted by path), ``workers`` used,
    ``store_note``: why the results are not in the review store (None: they are)."""

    folder: Path
    checks: list[EpisodeCheck] = field(default_factory=list)
    workers: int = 0
    statuses: tuple[str, ...] = ()
    store_note: str | None = None


def store_check(store: ReviewStore, check: EpisodeCheck, *, user: str, options: CheckOptions) -> None:
    """Put ``check`` (made with ``options``) in ``store``, replacing the episode's previous check; raises the
    store's errors."""
    store.put_check(check.episode, check.summary, check.flags, user=user, params_hash=check.params_hash,
                    preset=check.preset, physics_hash=check.physics_hash, error=check.error,
                    file_size=check.file_size, file_mtime_ns=check.file_mtime_ns,
                    details=check_details(check, options))  # fmt: skip


def _worker_count(requested: int | None, n: int) -> int:
    if requested is not None and requested < 1:
        raise TriageInputError(f"--workers {requested}: expected at least 1")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(requested or cores, n))


def check_folder(
    path: str | Path,
    *,
    state: StateDir,
    store: ReviewStore | None,
    user: str,
    statuses: Sequence[str] = (),
    workers: int | None = None,
    options: CheckOptions | None = None,
    skip_unchanged: bool = False,
    progress: Progress | None = None,
    on_result: Callable[[EpisodeCheck], object] | None = None,
) -> FolderCheck:
    """Check the episodes of ``path`` (a folder, searched recursively, or one episode file) whose review status
    is one of ``statuses`` (empty: all), in ``workers`` processes (default: one per core, at most one per
    episode). ``state``: the folder's review state (sidecars); ``store``: where the results go (None or
    read-only: nowhere, :attr:`FolderCheck.store_note` says so). ``skip_unchanged``: an episode whose stored check
    is still valid (:func:`~.reuse.reusable_check`) is not checked again; its stored results are reported.
    ``on_result(check)`` for each finished episode.
    :class:`TriageInputError` when ``path`` does not exist or a status is unknown."""
    how = options or CheckOptions()
    src = Path(path).expanduser().resolve()
    if not src.exists():
        raise TriageInputError(f"{path}: no such episode or folder")
    for s in statuses:
        if s not in STATUSES:
            raise TriageInputError(f"--status {s!r}: expected one of {', '.join(STATUSES)}")
    folder = state.data

    def listed(done: int, total: int) -> None:
        if progress is not None:
            progress("list episodes", done, total)

    # the workers start (seconds of imports) while the folder is listed
    pool = _start_pool(_worker_count(workers, 1 if src.is_file() else 1 << 16), EPISODES_PER_WORKER)
    try:
        listing = scan_folder(folder, progress=listed)
    except BaseException:
        pool.shutdown(cancel_futures=True)
        raise
    wanted = src.relative_to(folder).as_posix() if src.is_file() else None
    prefix = "" if src == folder or src.is_file() else src.relative_to(folder).as_posix() + "/"
    entries = [e for e in listing if (e.path == wanted if wanted else e.path.startswith(prefix))]
    reviews = store.all() if store is not None else {}
    status_of = {e.path: reviews[e.path].status if e.path in reviews else "unreviewed" for e in entries}
    if statuses:
        entries = [e for e in entries if status_of[e.path] in statuses]
    run = FolderCheck(folder=folder, statuses=tuple(statuses))
    if store is None or store.read_only:
        run.store_note = "no review store" if store is None else str(store.read_only_reason)
    done = 0

    def finish(check: EpisodeCheck) -> None:
        nonlocal done
        if store is not None and not store.read_only and check.reused_from is None:
            try:
                store_check(store, check, user=user, options=how)
            except (RobopaintError, ValueError) as exc:  # the report still has it
                check.notes.append(f"not saved in the review store: {exc}")
        run.checks.append(check)
        done += 1
        if on_result is not None:
            on_result(check)
        if progress is not None:
            progress("check episodes", done, len(entries))

    readable = [e for e in entries if e.ok]
    if skip_unchanged and store is not None:
        fresh = []
        for e in readable:
            reused = reusable_check(store, key=e.path, path=folder / e.path, size=e.size, mtime_ns=e.mtime_ns,
                                    objects=e.objects, status=status_of[e.path], options=how)  # fmt: skip
            if reused is None:
                fresh.append(e)
            else:
                finish(reused)
        readable = fresh
    for e in entries:
        if not e.ok:
            finish(EpisodeCheck(episode=e.path, path=str(folder / e.path), status=status_of[e.path],
                                error=e.error, file_size=e.size, file_mtime_ns=e.mtime_ns))  # fmt: skip
    if progress is not None:
        progress("check episodes", done, len(entries))
    if not readable:
        pool.shutdown(cancel_futures=True)
    else:
        run.workers = _worker_count(workers, len(readable))
        jobs = {e.path: (folder / e.path, status_of[e.path]) for e in readable}
        lost = _in_pool(pool, jobs, state, how, finish)
        # a worker that died (killed, out of memory) broke the pool and every episode in flight with it: each of
        # those is checked again alone, in a process of its own, so only the one that kills its worker fails
        def retried(check: EpisodeCheck) -> None:
            check.notes.append(f"checked again alone: its first worker died ({lost[check.episode]!r})")
            finish(check)

        for key in lost:
            again = _in_pool(_start_pool(1, 1), {key: jobs[key]}, state, how, retried)
            for name, exc in again.items():
                finish(EpisodeCheck(episode=name, path=str(folder / name), status=status_of[name],
                                    error=f"{folder / name}: the check's worker process died: "
                                          f"{type(exc).__name__}: {exc}"))  # fmt: skip
    run.checks.sort(key=lambda c: c.episode)
    return run


def _start_pool(workers: int, per_worker: int) -> ProcessPoolExecutor:
    """A pool of up to ``workers`` spawned processes, each replaced after ``per_worker`` tasks; as many as there
    are cores are started now, each with a task whose unpickling imports the check's modules."""
    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                               max_tasks_per_child=per_worker)  # fmt: skip
    for _ in range(min(workers, _worker_count(None, workers))):
        pool.submit(peak_rss_mb)
    return pool


def _in_pool(pool: ProcessPoolExecutor, jobs: Mapping[str, tuple[Path, str]], state: StateDir,
             options: CheckOptions, finish: Callable[[EpisodeCheck], None]) -> dict[str, BaseException]:  # fmt: skip
    """Check ``jobs`` ({key: (path, status)}) in ``pool`` (shut down after), ``finish`` each result; the episodes
    whose worker died (the pool broke), with why."""
    lost: dict[str, BaseException] = {}
    with pool:
        futures: dict[Future[EpisodeCheck], str] = {
            pool.submit(check_episode, path, key=key, state=state, options=options, status=status): key
            for key, (path, status) in jobs.items()
        }
        try:
            for future in as_completed(futures):
                try:
                    result = future.result()
                except BrokenProcessPool as exc:
                    lost[futures[future]] = exc
                else:
                    finish(result)
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    return lost
