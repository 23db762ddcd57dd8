"""How many CPUs this process keeps to: :func:`cpu_budget`, set by :func:`keep_to_cpus`.

A batch's task asks Ray for one CPU (see :mod:`robopaint_studio.batch.cluster`), and Ray places as many tasks on
a node as it has CPUs; a task whose libraries start a thread per core (FFmpeg's decoders, x264, OpenCV, Mesa's
software GL) takes more than it asked for, and its neighbours wait. A process that keeps to a budget sets it
once, before its first decode or draw; the video and export code read it where they choose a thread count.
Unset (the workstation, ``export``), each library uses what it finds.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

__all__ = ["CPUS_ENV", "cpu_budget", "drop_realtime", "keep_to_cpus", "realtime_threads"]

#: the environment variable holding the budget (inherited by the processes a task starts)
CPUS_ENV = "ROBOPAINT_CPUS"


def cpu_budget() -> int | None:
    """The CPUs this process keeps to, None when it keeps to none (an unset or unusable value)."""
    value = os.environ.get(CPUS_ENV, "")
    return int(value) if value.isdigit() and int(value) > 0 else None


def keep_to_cpus(n: int) -> None:
    """Keep this process (and those it starts) to ``n`` CPUs from now on: the video threads, OpenCV's, and Mesa's
    software GL (whose own variable is read when the first GL context is made)."""
    import cv2

    n = max(1, int(n))
    os.environ[CPUS_ENV] = str(n)
    os.environ["LP_NUM_THREADS"] = str(n)
    cv2.setNumThreads(n)


_REALTIME = {getattr(os, "SCHED_FIFO", -1), getattr(os, "SCHED_RR", -1)}


def _threads() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:  # not Linux: no per-thread policies to see
        return []


def realtime_threads() -> set[int]:
    """This process's threads (ids) running under a real-time policy (SCHED_FIFO / SCHED_RR)."""
    out = set()
    for tid in _threads():
        try:
            if os.sched_getscheduler(tid) in _REALTIME:
                out.add(tid)
        except OSError:  # the thread ended meanwhile
            continue
    return out


def drop_realtime(*, keep: Iterable[int] = ()) -> int:
    """Put this process's real-time threads, but ``keep``, back under SCHED_OTHER; how many were.

    Why: SVT-AV1 (our AV1 encoder) run as root switches the thread that opens it and every thread it starts to
    SCHED_FIFO priority 99, and threads and processes started later inherit it (a served workstation's Chromium,
    a test run's browser): on a small machine their busy threads then starve everything else.
    """
    dropped = 0
    for tid in realtime_threads() - set(keep):
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            dropped += 1
        except OSError:  # ended meanwhile, or not ours to change
            continue
    return dropped
