"""How many CPUs this process keeps to: :func:`cpu_budget`, set by :func:`keep_to_cpus`.

A batch's task asks Ray for one CPU (see :mod:`robopaint_studio.batch.cluster`), and Ray places as many tasks on
a node as it has CPUs; a task whose libraries start a thread per core (FFmpeg's decoders, x264, OpenCV, Mesa's
software GL) takes more than it asked for, and its neighbours wait. A process that keeps to a budget sets it
once, before its first decode or draw; the video and export code read it where they choose a thread count.
Unset (the workstation, ``export``), each library uses what it finds.
"""

from __future__ import annotations

import os

__all__ = ["CPUS_ENV", "cpu_budget", "keep_to_cpus"]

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
