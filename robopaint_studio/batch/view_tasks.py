"""An episode's views as Ray sub-tasks (``batch --view-tasks``): :class:`RayViewExecutor`.

By default a task paints its episode's views one after the other, on its one CPU. With sub-tasks, the export's
view pool (its clean plates, then each view's painting and encoding into the shard, on the shared filesystem) is
this executor: each call is a Ray task of its own, asking for one CPU, so the views of one episode are painted
side by side on whatever CPUs the cluster has free. The episode's task waits for them with ``ray.get``, which
gives its CPU back to Ray while it waits (a task waiting otherwise would hold a CPU its sub-tasks need).
Which is faster is measured in ``benchmarks/bench_batch.py --view-tasks``.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor, Future
from typing import Any, TypeVar

import ray

from ..cpus import keep_to_cpus
from .cluster import MAX_RETRIES, TASK_CPUS, view_resources

__all__ = ["RayViewExecutor"]

T = TypeVar("T")


def _run_view_call(fn: Callable[..., T], args: tuple[Any, ...], kwargs: dict[str, Any]) -> T:
    """A view's call, in a Ray worker that keeps to the CPU it asked for."""
    keep_to_cpus(TASK_CPUS)
    return fn(*args, **kwargs)


class _RayFuture(Future):
    """A sub-task's result: waited for with ``ray.get`` (so a waiting task lends its CPU), cancelled with Ray."""

    def __init__(self, ref: ray.ObjectRef) -> None:
        super().__init__()
        self._ref = ref

    def result(self, timeout: float | None = None) -> Any:
        return ray.get(self._ref, timeout=timeout)

    def exception(self, timeout: float | None = None) -> BaseException | None:
        try:
            ray.get(self._ref, timeout=timeout)
        except Exception as exc:  # noqa: BLE001 - the sub-task's failure is the answer
            return exc
        return None

    def cancel(self) -> bool:
        ray.cancel(self._ref)
        return True


class RayViewExecutor(Executor):
    """Runs each call as a Ray task of one CPU and the memory a ``size`` px view needs; must be used inside a Ray
    worker or driver (``ray.init`` done)."""

    def __init__(self, *, size: int) -> None:
        self._remote: Any = ray.remote(_run_view_call)
        self._asks = view_resources(size=size)
        self._submitted: list[_RayFuture] = []

    def submit(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> Future[T]:
        ref = self._remote.options(**self._asks, max_retries=MAX_RETRIES, retry_exceptions=False).remote(
            fn, args, kwargs
        )
        future = _RayFuture(ref)
        self._submitted.append(future)
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        refs = [f._ref for f in self._submitted]  # noqa: SLF001 - its own futures
        if cancel_futures:
            for ref in refs:
                ray.cancel(ref)
        elif wait and refs:
            ray.wait(refs, num_returns=len(refs))
        self._submitted.clear()
