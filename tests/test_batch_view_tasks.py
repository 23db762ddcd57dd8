"""Views as Ray sub-tasks: :class:`RayViewExecutor` runs each call as a Ray task (in another process, kept to
one CPU), its future gives the result or the call's own exception, and a task waiting on its sub-tasks lends its
CPU (on a one-CPU Ray, a task that submits one and waits for it still finishes)."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
import ray

from robopaint_studio.batch import RayViewExecutor
from robopaint_studio.cpus import cpu_budget


@pytest.fixture(scope="module")
def one_cpu_ray() -> Iterator[None]:
    ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def where_and_budget(x: int) -> tuple[int, int | None, int]:
    return os.getpid(), cpu_budget(), x * x


def fails(path: str) -> None:
    raise FileNotFoundError(path)


def paints_views(n: int) -> list[int]:
    """A task that, like an episode's, submits its views and waits for them."""
    views = RayViewExecutor(size=32)
    futures = [views.submit(where_and_budget, i) for i in range(n)]
    return [f.result()[2] for f in futures]


def test_each_call_is_a_ray_task_kept_to_one_cpu(one_cpu_ray: None) -> None:
    views = RayViewExecutor(size=32)
    pid, budget, value = views.submit(where_and_budget, 7).result(timeout=60)
    assert pid != os.getpid() and budget == 1 and value == 49


def test_a_failing_call_raises_its_own_error(one_cpu_ray: None) -> None:
    future = RayViewExecutor(size=32).submit(fails, "/no/such/plate.png")
    assert isinstance(future.exception(timeout=60), FileNotFoundError)
    with pytest.raises(FileNotFoundError, match="/no/such/plate.png"):
        future.result(timeout=60)


def test_a_task_waiting_on_its_views_lends_its_cpu(one_cpu_ray: None) -> None:
    # one CPU: the episode's task holds it until it waits; its sub-tasks run only because waiting gives it back
    assert ray.get(ray.remote(num_cpus=1)(paints_views).remote(3), timeout=120) == [0, 1, 4]
