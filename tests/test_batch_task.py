"""One episode's task, run as Ray would run it (here in this process): the LeRobot shard committed under
``OUT/.batch/shards`` with nothing partial left, the DF-2R file in ``OUT/df2r``, the try counted, the task
within its one CPU; run again it finds the committed shard and returns it as it is; a partial shard of a dead
try is removed; a refused episode is an outcome with its reason, never an exception."""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from robopaint_studio.batch import EpisodeJob, run_episode
from robopaint_studio.cpus import CPUS_ENV
from robopaint_studio.export.episode_shards import attempts_file, new_shard_folder, shards_dir
from robopaint_studio.export.episode_task import EpisodeExportOptions
from robopaint_studio.export.plan import plan_export
from robopaint_studio.review.state import StateDir
from robopaint_studio.triage import CheckOptions
from tests.batch_folder import episode_name, make_folder

NAME = episode_name(1)


@pytest.fixture(autouse=True)
def _own_cpu_budget(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """A task keeps its process to one CPU from then on (a Ray worker's own); here the test process is given
    back its own when the test ends."""
    import cv2

    threads = cv2.getNumThreads()
    monkeypatch.delenv(CPUS_ENV, raising=False)
    monkeypatch.setenv("LP_NUM_THREADS", os.environ.get("LP_NUM_THREADS", "1"))
    yield
    cv2.setNumThreads(threads)


@pytest.fixture(scope="module")
def job(short_sample: Path, tmp_path_factory: pytest.TempPathFactory) -> EpisodeJob:
    folder = make_folder(short_sample, tmp_path_factory.mktemp("task") / "episodes", [NAME])
    (planned,) = plan_export(folder).episodes
    return EpisodeJob(file=folder / NAME, planned=planned, state=StateDir(folder),
                      out=tmp_path_factory.mktemp("task") / "out", check=False, lerobot=True, df2r=True,
                      export_options=EpisodeExportOptions(size=32), check_options=CheckOptions())  # fmt: skip


def test_a_task_commits_its_shard_and_a_retry_returns_it_as_it_is(job: EpisodeJob) -> None:
    first = run_episode(job)
    assert first.ok and first.export == "exported" and first.frames > 0 and first.seconds > 0, first.error
    assert first.shard is not None and first.df2r == f"df2r/{NAME.replace('_glove.hdf5', '_dh13.hdf5')}"
    assert (job.out / first.df2r).is_file()
    # it kept to the one CPU it asks Ray for (no decoder, encoder or plate threads beside its own)
    assert 0 < first.cpu_seconds <= 1.15 * first.seconds, (first.cpu_seconds, first.seconds)
    assert [p.name for p in shards_dir(job.out).iterdir()] == [first.shard]  # no partial, no probe left
    shard = shards_dir(job.out) / first.shard
    entries = json.loads((shard / "manifest.json").read_text())["episodes"]
    assert [Path(e["source"]).name for e in entries] == [NAME]
    files = {p: p.stat().st_mtime_ns for p in shard.rglob("*") if p.is_file()}

    dead = new_shard_folder(job.out, first.shard)  # a try that died half-way
    (dead / "manifest.json").write_text("{")
    again = run_episode(replace(job, df2r=False))
    assert again.ok and again.export == "skipped" and again.shard == first.shard
    assert not dead.exists() and {p: p.stat().st_mtime_ns for p in shard.rglob("*") if p.is_file()} == files
    assert len(attempts_file(job.out, NAME).read_text().splitlines()) == 2  # each try adds its line


def test_a_refused_episode_is_an_outcome_not_an_exception(job: EpisodeJob) -> None:
    refused = replace(job.planned, params=None, refused="its parameters are unknown")
    outcome = run_episode(replace(job, planned=refused, out=job.out.parent / "refused"))
    assert not outcome.ok and outcome.error == "refused: its parameters are unknown" and outcome.shard is None
