"""What an export will write, decided before it starts (:func:`plan_export`), on real sample episodes: the
episodes asked for with their parameters and views, each refusal alone with its reason (an unreadable file, a
view it does not have), every other file accounted for; the per-file work runs through the ``map_files`` given
(a batch's Ray tasks), each file once, the plan the same as here."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pytest

from robopaint_studio.episode.catalog import serial_map
from robopaint_studio.export import plan_export
from robopaint_studio.review.store import ReviewStore
from tests.batch_folder import episode_name, make_folder

NAMES = [episode_name(i) for i in range(2)]
BROKEN = "episode_000009_000000_R3_S01_glove.hdf5"


@pytest.fixture(scope="module")
def folder(short_sample: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = make_folder(short_sample, tmp_path_factory.mktemp("plan") / "episodes", NAMES)
    (folder / BROKEN).write_bytes(b"not an HDF5 file at all")
    (folder / "notes.h5").write_bytes(b"")
    with ReviewStore.open(folder) as store:
        store.set_status(BROKEN, "approved", user="alice")
        store.set_status("notes.h5", "rejected", user="alice")
    return folder


class Recording:
    """A ``map_files`` that runs the items last first (as tasks may finish) and records every call."""

    def __init__(self) -> None:
        self.calls: list[int] = []

    def __call__(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        self.calls.append(len(items))
        return list(reversed([fn(item) for item in reversed(items)]))


def test_a_plan_names_parameters_and_views_and_refuses_each_bad_episode_alone(folder: Path) -> None:
    plan = plan_export(folder, views=["RGB_Camera0"])
    by_path = {e.path: e for e in plan.episodes}
    assert sorted(by_path) == sorted([*NAMES, BROKEN])
    for name in NAMES:
        e = by_path[name]
        assert e.refused is None and e.views == ("RGB_Camera0",) and e.params is not None
        assert e.params_hash == e.params.hash() and e.frames > 0
    assert by_path[BROKEN].refused is not None and by_path[BROKEN].refused.startswith("unreadable: ")
    assert by_path[BROKEN].error is not None
    assert [s.path for s in plan.skipped] == ["notes.h5"] and plan.skipped[0].status == "rejected"
    missing = {e.path: e for e in plan_export(folder, views=["RGB_Camera1"]).episodes}
    for name in NAMES:
        assert missing[name].refused is not None and "no view 'RGB_Camera1'" in missing[name].refused
        assert "RGB_Camera0" in missing[name].refused and missing[name].params is None  # what there is, named


def test_the_per_file_work_runs_through_map_files_and_gives_the_same_plan(
    folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ROBOPAINT_CACHE", str(tmp_path / "cache"))  # no catalog cached: every file described
    mapped = Recording()
    ours = plan_export(folder, views=["RGB_Camera0"], map_files=mapped)
    # every file described once (the broken one and the skipped one too), then the two readable episodes' views
    assert mapped.calls == [4, 2]
    theirs = plan_export(folder, views=["RGB_Camera0"], map_files=serial_map)
    assert [(e.path, e.views, e.params_hash, e.refused) for e in ours.episodes] == [
        (e.path, e.views, e.params_hash, e.refused) for e in theirs.episodes
    ]
    again = Recording()
    plan_export(folder, views=["RGB_Camera0"], map_files=again)  # the listing cached now: only the views read
    assert again.calls == [0, 2]
