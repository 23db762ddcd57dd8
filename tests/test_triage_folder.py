"""A folder checked in spawned worker processes: which episodes (a subfolder, one file, by review status), the
results in the review store as they come, progress and one callback per episode, and what is refused."""

from __future__ import annotations

import shutil
import threading
import time
from pathlib import Path

import psutil
import pytest

from robopaint_studio.review import ReviewStore, StateDir
from robopaint_studio.triage import CheckOptions, EpisodeCheck, FolderCheck, TriageInputError, check_folder


@pytest.fixture(scope="module")
def folder(sample: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("folder") / "data"
    (root / "sub").mkdir(parents=True)
    shutil.copy(sample, root / "top_glove.hdf5")
    shutil.copy(sample, root / "sub" / "b_glove.hdf5")
    (root / "sub" / "broken_glove.hdf5").write_bytes(b"not HDF5 at all" * 100)
    return root


def test_a_subfolder_is_checked_in_workers_and_stored(folder: Path) -> None:
    seen: list[EpisodeCheck] = []
    stages: list[tuple[str, int, int]] = []
    with ReviewStore.open(folder) as store:
        store.set_status("sub/b_glove.hdf5", "needs_work", user="ana")
        run = check_folder(folder / "sub", state=StateDir(folder), store=store, user="triage", workers=4,
                           progress=lambda s, d, n: stages.append((s, d, n)), on_result=seen.append)  # fmt: skip
        assert [c.episode for c in run.checks] == ["sub/b_glove.hdf5", "sub/broken_glove.hdf5"]
        assert run.workers == 1 and run.store_note is None  # one readable episode: one worker
        assert sorted(c.episode for c in seen) == [c.episode for c in run.checks]
        good, broken = run.checks
        assert good.error is None and good.status == "needs_work" and good.worker_peak_rss_mb
        assert broken.error is not None and "broken_glove.hdf5" in broken.error
        assert stages[-1] == ("check episodes", 2, 2) and any(s == "list episodes" for s, _, _ in stages)
        stored = {c.episode: c for c in store.checks()}
        assert set(stored) == {"sub/b_glove.hdf5", "sub/broken_glove.hdf5"}
        assert stored["sub/b_glove.hdf5"].quality_flags == len(good.flags) > 0
        assert store.check_flags("sub/b_glove.hdf5") == sorted(good.flags)
        assert store.get("sub/b_glove.hdf5").status == "needs_work"


def test_the_status_filter_and_a_single_file(folder: Path) -> None:
    with ReviewStore.open(folder) as store:
        none = check_folder(folder, state=StateDir(folder), store=store, user="triage", statuses=["rejected"])
        assert none.checks == [] and none.workers == 0 and none.statuses == ("rejected",)
    one = check_folder(folder / "sub" / "broken_glove.hdf5", state=StateDir(folder), store=None, user="triage")
    assert [c.episode for c in one.checks] == ["sub/broken_glove.hdf5"] and one.store_note == "no review store"


def test_a_worker_killed_mid_check_costs_a_retry_not_the_folder(folder: Path) -> None:
    """The kernel's OOM killer, or a user, ends a worker: the pool breaks; each episode it took with it is checked
    again alone, and every episode still gets its numbers."""
    result: list[FolderCheck] = []
    thread = threading.Thread(target=lambda: result.append(
        check_folder(folder, state=StateDir(folder), store=None, user="t", workers=2, statuses=(),
                     options=CheckOptions(check_video=False))))  # fmt: skip
    thread.start()
    me = psutil.Process()
    killed = None
    deadline = time.monotonic() + 120
    while killed is None and time.monotonic() < deadline:
        workers = [p for p in me.children(recursive=True) if "resource_tracker" not in " ".join(p.cmdline())]
        if len(workers) >= 2:
            time.sleep(4.0)  # importing, then checking
            workers[0].kill()
            killed = workers[0].pid
        time.sleep(0.1)
    thread.join(600)
    assert killed is not None and result, "no worker to kill"
    (run,) = result
    readable = [c for c in run.checks if "broken" not in c.episode]
    assert len(readable) == 2 and all(c.error is None for c in readable), [c.error for c in readable]
    assert all(c.success is not None for c in readable)
    assert any(n.startswith("checked again alone: its first worker died") for c in readable for n in c.notes)


def test_what_cannot_be_checked_is_refused(folder: Path) -> None:
    state = StateDir(folder)
    with pytest.raises(TriageInputError, match="no such episode or folder"):
        check_folder(folder / "missing", state=state, store=None, user="t")
    with pytest.raises(TriageInputError, match="expected one of"):
        check_folder(folder, state=state, store=None, user="t", statuses=["maybe"])
    with pytest.raises(TriageInputError, match="--workers 0"):
        check_folder(folder / "top_glove.hdf5", state=state, store=None, user="t", workers=0)
