"""Ray for a batch: a local Ray started on this machine, or an existing cluster joined (:func:`connect`), and
what one episode's task asks of it (:func:`task_resources`).

Without an address a batch starts Ray here (no server to set up; stopped when the batch ends). With one
(``auto``: the cluster that ``ray start`` made on this machine; ``HOST:PORT``: its head) it joins that cluster and
leaves it running. A Ray already initialised in this process (a test's, a notebook's) is used as it is.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, TypeVar

import ray

from ..errors import RobopaintError

__all__ = [
    "MAX_RETRIES",
    "PLAN_CHUNK",
    "TASK_CPUS",
    "BatchClusterError",
    "RayCluster",
    "connect",
    "ray_map",
    "task_resources",
    "view_resources",
]

#: tries after the first when the worker process running an episode dies (killed, out of memory, node lost)
MAX_RETRIES = 3

#: CPUs one episode's task asks for, and keeps to (its work is one thread: see :mod:`robopaint_studio.cpus`)
TASK_CPUS = 1

#: files per planning task at most: a task's start is small against its files, and a big folder spreads out
PLAN_CHUNK = 16

#: bytes a task takes whatever its episode: the interpreter, MuJoCo, the models, the renderer
_BASE_MEMORY = 768 * 2**20
#: bytes per source frame: the retargeting's per-frame arrays, the replay and the physics check's state
_PER_FRAME = 256 * 1024
#: bytes per painted frame's pixel kept while encoding (the encoder's queue, the frame, its resized copy)
_PER_PIXEL = 12


class BatchClusterError(RobopaintError, RuntimeError):
    """Ray could not be started or joined (the message says which address and why)."""


@dataclass(frozen=True)
class RayCluster:
    """The Ray a batch runs on: ``cpus`` its CPUs in all, ``nodes`` its live nodes, ``dashboard`` the
    dashboard's URL (None: not running), ``local``: started by this batch (stopped at its end)."""

    cpus: int
    nodes: int
    dashboard: str | None
    local: bool


@contextmanager
def connect(*, address: str | None, workers: int | None, dashboard: bool) -> Iterator[RayCluster]:
    """Ray for the batch: the running one of this process, else the cluster at ``address``, else a local one
    with ``workers`` CPUs (default: this machine's), the dashboard only with ``dashboard``."""
    started = False
    if not ray.is_initialized():
        try:
            if address is None:
                # "local": a new Ray here even where RAY_ADDRESS or a `ray start` on this machine names another
                context = ray.init(address="local", num_cpus=workers, include_dashboard=dashboard, log_to_driver=False,
                                   configure_logging=False)  # fmt: skip
            else:
                context = ray.init(address=address, log_to_driver=False, configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = "a local Ray" if address is None else f"the Ray cluster at {address!r}"
            raise BatchClusterError(f"could not start {where}: {exc}") from exc
        started = True
        url = context.dashboard_url or None
    else:
        url = None
    try:
        nodes = [n for n in ray.nodes() if n.get("Alive")]
        cpus = int(ray.cluster_resources().get("CPU", 0))
        yield RayCluster(cpus=max(1, cpus), nodes=len(nodes), dashboard=f"http://{url}" if url else None,
                         local=started and address is None)  # fmt: skip
    finally:
        if started:
            ray.shutdown()


def task_resources(*, frames: int, views: int, size: int) -> dict[str, float]:
    """What one episode's task asks Ray for: one CPU (its work is one thread) and the memory its episode needs
    (bytes: a base, per frame, per painted pixel), so that Ray places no more tasks on a node than fit."""
    memory = _BASE_MEMORY + frames * _PER_FRAME + views * size * size * 3 * _PER_PIXEL
    return {"num_cpus": TASK_CPUS, "memory": float(memory)}


def view_resources(*, size: int) -> dict[str, float]:
    """What one view's sub-task (``--view-tasks``: its clean plate, or its painting and encoding) asks Ray for:
    one CPU and the memory of a task with one ``size`` px view (its episode's replay travels with it)."""
    return task_resources(frames=0, views=1, size=size)


_In = TypeVar("_In")
_Out = TypeVar("_Out")


def _map_chunk(fn: Callable[[_In], _Out], items: Sequence[_In]) -> list[_Out]:
    return [fn(item) for item in items]


def ray_map(fn: Callable[[_In], _Out], items: Sequence[_In]) -> list[_Out]:
    """``[fn(i) for i in items]`` as Ray tasks of one CPU (a batch's plan: describing the files, reading their
    views; a :data:`~robopaint_studio.episode.catalog.FileMap`), spread over the cluster's CPUs in chunks of at
    most :data:`PLAN_CHUNK` items, results in order."""
    if not items:
        return []
    cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
    chunk = max(1, min(PLAN_CHUNK, math.ceil(len(items) / cpus)))
    remote: Any = ray.remote(_map_chunk).options(num_cpus=TASK_CPUS, max_retries=MAX_RETRIES)
    refs = [remote.remote(fn, list(items[i : i + chunk])) for i in range(0, len(items), chunk)]
    return [out for part in ray.get(refs) for out in part]
