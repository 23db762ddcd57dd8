"""Worker processes for painting and encoding views: MuJoCo holds the interpreter while it draws, so views in
threads would take turns. Workers are spawned (never forked: the exporter may run inside the workstation's
server, with threads and GL contexts of its own), each paints with a GL context of its own, and each exits as
soon as the process that started it is gone (a killed export leaves no worker writing behind it).

A program that exports from its own script must guard its entry point (``if __name__ == "__main__":``), as
every program that spawns processes must; the ``robopaint-studio`` command does.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor

__all__ = ["view_pool"]


def view_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned worker processes (at least one)."""
    return ProcessPoolExecutor(
        max(1, int(workers)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_worker_init,
        initargs=(os.getpid(),),
    )


def _worker_init(parent: int) -> None:
    """Exit when ``parent`` is gone; Mesa's software GL draws with one thread (unless ``LP_NUM_THREADS`` says
    otherwise): the workers already keep every core busy."""
    os.environ.setdefault("LP_NUM_THREADS", "1")

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(1)

    threading.Thread(target=watch, name="orphan-guard", daemon=True).start()
