"""``--skip-unchanged``: a stored check comes back as it was while nothing it depends on changed, and is made again
when the file, the options or the parameters differ."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from robopaint_studio.review import ReviewStore, StateDir
from robopaint_studio.triage import CheckOptions, check_folder, reusable_check


@pytest.fixture(scope="module")
def checked(sample: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("reuse") / "data"
    folder.mkdir()
    shutil.copy(sample, folder / "a_glove.hdf5")
    with ReviewStore.open(folder) as store:
        check_folder(folder, state=StateDir(folder), store=store, user="first", options=CheckOptions(check_video=False))
    return folder


def test_an_unchanged_episode_is_reported_from_the_store(checked: Path) -> None:
    with ReviewStore.open(checked) as store:
        before = store.check("a_glove.hdf5")
        history = len(store.history("a_glove.hdf5"))
        run = check_folder(checked, state=StateDir(checked), store=store, user="second", skip_unchanged=True,
                           options=CheckOptions(check_video=False))  # fmt: skip
        (again,) = run.checks
        assert before is not None and again.reused_from == before.checked_at and run.workers == 0
        assert again.summary == before.summary and again.flags == store.check_flags("a_glove.hdf5")
        assert again.anomalies == before.details["anomalies"] and len(again.anomalies) == 2
        assert len(store.history("a_glove.hdf5")) == history  # nothing new was recorded
        record = store.check("a_glove.hdf5")
        assert record is not None and record.checked_by == "first"


def test_other_options_or_a_changed_file_are_checked_again(checked: Path) -> None:
    path = checked / "a_glove.hdf5"
    with ReviewStore.open(checked) as store:
        st = path.stat()
        same = {"key": "a_glove.hdf5", "path": path, "size": st.st_size, "mtime_ns": st.st_mtime_ns,
                "objects": ("bottle", "cup"), "status": "unreviewed"}  # fmt: skip
        assert reusable_check(store, **same, options=CheckOptions(check_video=False)) is not None
        assert reusable_check(store, **same, options=CheckOptions(check_video=True)) is None
        assert reusable_check(store, **same, options=CheckOptions(check_video=False, arm="panda")) is None
        assert reusable_check(store, **{**same, "objects": ()}, options=CheckOptions(check_video=False)) is None
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # the file was written again
        run = check_folder(checked, state=StateDir(checked), store=store, user="third", skip_unchanged=True,
                           options=CheckOptions(check_video=False))  # fmt: skip
        assert run.checks[0].reused_from is None and run.workers == 1
        record = store.check("a_glove.hdf5")
        assert record is not None and record.checked_by == "third" and record.file_mtime_ns == path.stat().st_mtime_ns
