"""``run_batch`` on a real local Ray (one per module: 2 CPUs, no dashboard) and real sample episodes: a worker
killed mid-episode is retried and the episode lands once; a corrupt episode fails alone; one worker and two give
byte-identical ``data/`` and ``meta/``; a ``robopaint-studio batch`` driver killed (SIGKILL) after its first
episode is re-run and resumes to the same dataset; a finished batch run again does nothing twice."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import ray

from robopaint_studio.batch import REPORT_NAME, BatchCounts, BatchReport, run_batch
from tests.batch_folder import TACTILE, dataset_files, episode_name, make_folder

REPO = Path(__file__).resolve().parents[1]
NAMES = [episode_name(i) for i in range(3)]
GOOD, CORRUPT = NAMES[:2], NAMES[2]
#: what every run of this module asks for: the LeRobot export only, of one tiny view
ARGS = {"steps": ("export",), "size": 32}


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def folder(short_sample: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_folder(short_sample, tmp_path_factory.mktemp("batch") / "episodes", NAMES, corrupt=[CORRUPT])


@pytest.fixture(scope="module")
def one_worker(local_ray: None, folder: Path, tmp_path_factory: pytest.TempPathFactory) -> BatchReport:
    return run_batch(path=folder, out=tmp_path_factory.mktemp("one") / "out", workers=1, **ARGS)


def _kill_first_try(out: Path, name: str, after_s: float, killed: list[int]) -> None:
    """SIGKILL the worker process of ``name``'s first try (its pid: the task's line in ``OUT/.batch/attempts``)."""
    pids = out / ".batch" / "attempts" / f"{name.removesuffix('.hdf5')}.pids"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not pids.exists():
        time.sleep(0.05)
    time.sleep(after_s)  # into the episode: retargeting, replaying or painting it
    pid = int(pids.read_text().split()[0])
    os.kill(pid, signal.SIGKILL)
    killed.append(pid)


@pytest.fixture(scope="module")
def two_workers(local_ray: None, folder: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[BatchReport,
                                                                                                   list[int]]:
    """Two workers; the worker running the first episode is killed two seconds into it."""
    out = tmp_path_factory.mktemp("two") / "out"
    killed: list[int] = []
    killer = threading.Thread(target=_kill_first_try, args=(out, GOOD[0], 2.0, killed), daemon=True)
    killer.start()
    counts: list[BatchCounts] = []
    report = run_batch(path=folder, out=out, workers=2, progress=counts.append, **ARGS)
    killer.join(5)
    assert counts[-1].done == 2 and counts[-1].failed == 1 and counts[-1].running == 0
    assert max(c.running for c in counts) == 2 and counts[-1].frames == sum(report.episodes[n].frames for n in GOOD)
    return report, killed


def test_a_killed_worker_is_retried_and_its_episode_lands_once(two_workers: tuple[BatchReport, list[int]]) -> None:
    report, killed = two_workers
    assert len(killed) == 1
    first = report.episodes[GOOD[0]]
    assert first.ok and first.attempts == 2 and first.frames > 0
    assert report.episodes[GOOD[1]].ok and report.episodes[GOOD[1]].attempts == 1
    shards = sorted(p.name for p in (report.out / ".batch" / "shards").iterdir())
    assert shards == sorted(report.episodes[n].shard for n in GOOD)  # committed once each, no partial left
    manifest = json.loads((report.out / "lerobot" / "manifest.json").read_text())
    sources = [Path(e["source"]).name for e in manifest["episodes"]]
    assert sources == GOOD  # once each, in sorted source order
    info = json.loads((report.out / "lerobot" / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 2 and info["total_frames"] == sum(report.episodes[n].frames for n in GOOD)


def test_a_corrupt_episode_fails_alone_with_its_error_in_the_report(two_workers: tuple[BatchReport,
                                                                                         list[int]]) -> None:
    report, _ = two_workers
    assert report.failed == [CORRUPT]
    saved = json.loads((report.out / REPORT_NAME).read_text())
    bad = saved["episodes"][CORRUPT]
    assert bad["status"] == "failed" and CORRUPT in bad["error"] and TACTILE in bad["error"]
    assert "(5-7)" in bad["error"]
    good = saved["episodes"][GOOD[0]]
    assert good["status"] == "done" and good["error"] is None and good["attempts"] == 2
    assert good["frames"] > 0 and 0 < good["seconds"] <= good["wall_seconds"]
    assert saved["totals"] == {"episodes": 3, "done": 2, "failed": 1, "frames": report.totals()["frames"]}
    assert f"FAILED  {CORRUPT}: " in report.summary() and "2 done" in report.summary()


def test_one_worker_and_two_give_the_same_dataset(one_worker: BatchReport,
                                                  two_workers: tuple[BatchReport, list[int]]) -> None:
    ref = dataset_files(one_worker.out / "lerobot")
    assert any(k.startswith("data/") for k in ref) and any(k.startswith("meta/") for k in ref)
    assert dataset_files(two_workers[0].out / "lerobot") == ref
    assert one_worker.failed == [CORRUPT] and all(one_worker.episodes[n].attempts == 1 for n in GOOD)


def test_a_finished_batch_run_again_does_nothing_twice(one_worker: BatchReport, folder: Path) -> None:
    before = dataset_files(one_worker.out / "lerobot")
    again = run_batch(path=folder, out=one_worker.out, workers=2, **ARGS)
    assert again.resumed == 2 and [n for n, o in again.episodes.items() if o.ok] == GOOD
    assert again.failed == [CORRUPT]  # a failed episode is tried again (and fails again)
    assert dataset_files(again.out / "lerobot") == before


def test_a_killed_driver_resumes_to_the_same_dataset(one_worker: BatchReport, folder: Path, tmp_path: Path) -> None:
    """``robopaint-studio batch`` (its own local Ray, one worker) is killed with SIGKILL once its first episode is
    in the manifest; run again, it skips that episode and ends with the uninterrupted run's data/ and meta/."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "robopaint_studio.cli", "batch", str(folder), "-o", str(out), "--steps", "export",
           "--size", "32", "--workers", "1"]  # fmt: skip
    manifest = out / ".batch" / "manifest.json"
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            if manifest.exists() and json.loads(manifest.read_text())["episodes"]:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the batch ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)  # the driver only: its Ray is left to notice
    finally:
        proc.wait(30)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # what of its local Ray is left in its session
    done = json.loads(manifest.read_text())["episodes"]
    assert list(done) == [GOOD[0]] and not (out / "lerobot").exists()
    resumed = run_batch(path=folder, out=out, workers=2, **ARGS)
    assert resumed.resumed == 1 and resumed.episodes[GOOD[1]].ok
    assert dataset_files(out / "lerobot") == dataset_files(one_worker.out / "lerobot")
