"""The studio's physics check (robopaint_studio.app.studio.physics), driven through the studio API on a copy of
the sample episode: the check runs in a worker with progress and gives what the physics package gives for the
same retargeting, Cancel and a newer check stop it, the ghost is the simulated pose, the failure frames are
timeline marks, a parameter change makes the result stale and, with re-checking on, checks again; an episode
that cannot be simulated says why.

One studio serves the module (opening and solving the sample is the expensive part); the first test needs it
before any check has finished (a finished check is kept and shown again at once, with nothing to cancel)."""

from __future__ import annotations

import dataclasses
import shutil
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import h5py
import numpy as np
import pytest

from robopaint_studio.app.panels.episodes import SORTS, sort_rows
from robopaint_studio.app.panels.physics import physics_result_markdown
from robopaint_studio.app.studio import PhysicsJob, Studio
from robopaint_studio.physics import PhysicsInputError, check_physics, failure_frames, physics_params_for_preset
from robopaint_studio.retarget import retarget_episode

TIMEOUT_S = 600.0


@pytest.fixture(scope="module")
def studio(sample: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Studio]:
    """A studio on a folder with a copy of the sample, opened and solved with its preset."""
    folder = tmp_path_factory.mktemp("physics") / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    shutil.copy(sample, folder / "a_copy_glove.hdf5")  # listed first, never checked: sorting moves it
    studio = Studio(folder, user="tester", proxy=False)
    studio.refresh_catalog()
    studio.open(sample.name)
    assert studio.job is not None and studio.job.wait(TIMEOUT_S), "the episode solve did not finish"
    try:
        yield studio
    finally:
        studio.close()


def wait_until(predicate: Callable[[], bool], *, what: str) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


def finished(job: PhysicsJob | None) -> PhysicsJob:
    assert job is not None and job.wait(TIMEOUT_S), "the physics check did not finish"
    return job


def test_cancel_and_a_newer_check_stop_the_check_under_way(studio: Studio) -> None:
    assert studio.physics_run is None, "this test must run before any check of the module has finished"
    seen: list[tuple[PhysicsJob, str, tuple[int, int], float]] = []
    newer: list[PhysicsJob] = []
    ended: list[PhysicsJob] = []
    lock = threading.Lock()

    def on_progress(job: PhysicsJob) -> None:
        with lock:
            seen.append((job, job.stage, job.progress, job.fraction()))
            if job.stage != "simulate":
                return
            if job is first and not job.cancel_requested:
                studio.cancel_physics_check()  # the Cancel button, mid-simulation
            elif job is second and not newer:
                newer.append(studio.start_physics_check())  # a newer check replaces this one

    studio.on("physics_progress", on_progress)
    studio.on("physics", ended.append)
    first = None
    first = studio.start_physics_check()
    finished(first)
    assert first.cancelled and first.run is None and first.error is None
    assert studio.physics_run is None  # nothing shown: a cancelled check leaves the result as it was
    assert any(s[0] is first and s[1] == "simulate" for s in seen)  # it was cancelled while simulating

    second = None
    second = studio.start_physics_check()
    finished(second)
    assert newer, "the second check never reached its simulation"
    third = finished(newer[0])
    assert second.cancelled and second.run is None
    assert third.run is not None and studio.physics_run is third.run and not studio.physics_stale()
    assert ended[:3] == [first, second, third]  # each ends with one "physics" event
    # the progress a person sees: retargeting, then simulating up to the last frame, never going back
    stages = [s[1] for s in seen if s[0] is third]
    assert stages[0] == "retarget" and stages[-1] == "simulate" and "retarget" not in stages[stages.index("simulate"):]
    done, total = [s[2] for s in seen if s[0] is third][-1]
    assert done == total > 0 and third.fraction() == 1.0
    fractions = [s[3] for s in seen if s[0] is third]
    assert fractions == sorted(fractions) and 0.0 <= fractions[0] < 0.5 < fractions[-1] <= 1.0


def test_the_check_is_the_physics_packages_check_of_the_same_retargeting(studio: Studio) -> None:
    run = studio.physics_run if studio.physics_run is not None else finished(studio.start_physics_check()).run
    assert run is not None
    ep = studio.current
    assert ep is not None and run.relative == ep.relative
    assert run.params_hash == studio.params.hash() and run.preset == studio.preset_label()
    assert run.physics_hash == physics_params_for_preset(ep.preset).hash()  # the preset's [physics] table
    # the same replay, run here with the library: the studio changed nothing on the way
    result = retarget_episode(ep.episode, params=studio.params, preset=ep.preset, session=ep.session)
    expected = check_physics(ep.episode, result, params=run.physics)
    assert run.check.n_frames == ep.n_frames and run.check.object_name == expected.object_name
    assert run.check.success == expected.success and run.check.reason == expected.reason
    got, want = run.check.summary(), expected.summary()
    for name in ("sim_contact_error_mean_mm", "object_pos_dev_max_mm", "sim_penetration_max_mm"):
        assert got[name] == pytest.approx(want[name], rel=1e-6, nan_ok=True), name
    np.testing.assert_allclose(run.check.T_world_obj_sim, expected.T_world_obj_sim, atol=1e-9)


def test_the_ghost_is_the_simulated_object_at_the_frame(studio: Studio) -> None:
    run = studio.physics_run
    assert run is not None
    T = run.check.T_world_obj_sim
    simulated = np.flatnonzero(np.isfinite(T).all(axis=(1, 2)))
    assert len(simulated) > studio.current.n_frames // 2
    for frame in (int(simulated[0]), int(simulated[len(simulated) // 2]), int(simulated[-1])):
        name, pose = studio.ghost_pose(frame)
        assert name == run.check.object_name
        np.testing.assert_array_equal(pose, T[frame])
    # it moved: the ghost is not the starting pose held still
    assert np.linalg.norm(T[simulated[-1], :3, 3] - T[simulated[0], :3, 3]) > 0.02
    before = np.flatnonzero(~np.isfinite(T).all(axis=(1, 2)))
    if len(before):
        assert studio.ghost_pose(int(before[0])) is None  # not simulated yet: no ghost
    assert studio.ghost_pose(studio.current.n_frames) is None


def test_failure_frames_are_timeline_marks(studio: Studio) -> None:
    run = studio.physics_run
    assert run is not None
    check, params = run.check, run.physics
    marks = set(studio.timeline_marks().frames.get("physics", ()))
    over = np.flatnonzero(np.nan_to_num(check.object_pos_dev_mm) > params.follow_pos_mm)
    turned = np.flatnonzero(np.nan_to_num(check.object_rot_dev_deg) > params.follow_rot_deg)
    assert set(over.tolist()) | set(turned.tolist()) <= marks
    if check.drop_frame is not None:
        assert check.drop_frame in marks
    failures = failure_frames(check, params)
    assert marks == set(np.concatenate(list(failures.values())).tolist())
    if marks:  # next / previous mark reach them like any other mark
        first = min(marks)
        assert studio.timeline_marks().step(first - 1 if first > 0 else -1, +1, kinds=["physics"]) == first


def test_the_result_names_its_parameters_and_goes_stale_when_they_change(studio: Studio) -> None:
    run = studio.physics_run
    assert run is not None and not studio.physics_stale()
    original = studio.params
    studio.set_params(original.replace(lambda_dir=original.lambda_dir + 0.01), solve_episode=False)
    assert studio.physics_stale() and studio.physics_run is run
    text = physics_result_markdown(run, params_hash=studio.params.hash(), physics_hash=run.physics_hash,
                                   failures=failure_frames(run.check, run.physics))  # fmt: skip
    assert run.params_hash in text and "Stale" in text
    studio.set_params(original, solve_episode=False)
    assert not studio.physics_stale()
    fresh = physics_result_markdown(run, params_hash=original.hash(), physics_hash=run.physics_hash,
                                    failures=failure_frames(run.check, run.physics))  # fmt: skip
    assert "Stale" not in fresh and ("Success: the grasp holds" in fresh) == run.check.success
    assert f"{run.check.summary()['sim_contact_error_mean_mm']:.1f} mm" in fresh


def test_rechecking_after_an_edit_shows_an_opened_hand_fail(studio: Studio) -> None:
    ep = studio.current
    assert ep is not None
    held = studio.physics_run
    studio.set_physics_auto(True)
    try:
        opened = studio.params.replace(tactile_weight=0.0, lambda_pos=0.0)  # nothing pulls the fingers onto it
        studio.set_params(opened, solve_episode=True)
        assert studio.physics_stale()

        def rechecked() -> bool:
            job = studio.physics_job
            return job is not None and job.params_hash == opened.hash() and job.done

        wait_until(rechecked, what="the re-check after the solve of the new parameters")
        job = studio.physics_job
        assert job is not None and job.run is not None, f"the re-check did not finish: {job}"
        run = studio.physics_run
        assert run is job.run and run.params_hash == opened.hash() and not studio.physics_stale()
        assert not run.check.success and run.check.reason
        if run.check.drop_frame is not None:
            assert run.check.drop_frame in studio.timeline_marks().frames["physics"]
        # the episode list has this session's newest numbers, and sorts on them
        rows = studio.physics_rows()
        assert set(rows) == {ep.relative}  # the copy was never checked (nor is it in the store)
        row = rows[ep.relative]
        assert row.source == "session" and row.success is False and row.params_hash == opened.hash()
        assert row.deviation_max_mm == pytest.approx(run.check.summary()["object_pos_dev_max_mm"])
        listed = [(e, r) for e, r in studio.episodes() if e.ok]
        assert [e.path for e, _ in listed] == ["a_copy_glove.hdf5", ep.relative]
        for by in SORTS[1:]:  # checked first, the never-checked copy last
            assert [e.path for e, _ in sort_rows(listed, rows, by)] == [ep.relative, "a_copy_glove.hdf5"]
        assert sort_rows(listed, rows, SORTS[0]) == listed
        with pytest.raises(ValueError, match="sort must be one of"):
            sort_rows(listed, rows, "by mood")
    finally:
        studio.set_physics_auto(False)
    assert held is not None and held.params_hash != studio.params.hash()


def test_the_result_text_from_a_file_is_escaped(studio: Studio) -> None:
    run = studio.physics_run
    assert run is not None
    hostile = dataclasses.replace(run, check=dataclasses.replace(run.check, object_name="<img src=x onerror=1>",
                                                                 notes=["<script>x</script>"]))  # fmt: skip
    text = physics_result_markdown(hostile, params_hash=run.params_hash, physics_hash=run.physics_hash, failures={})
    assert "<img" not in text and "<script" not in text and "&lt;script&gt;" in text


def test_the_folder_checks_quality_flags_are_timeline_marks(studio: Studio) -> None:
    """What ``robopaint-studio check`` stored for the episode (its quality flags) is marked Q on the timeline
    with next/previous, apart from the reviewers' own flags."""
    from robopaint_studio.review import CheckFlag

    ep = studio.current
    assert ep is not None
    flags = [CheckFlag(12, "wrist_jump", "0.3 m in one frame", 12), CheckFlag(40, "stuck_pad", "right S6L", 44)]
    studio.store.put_check(ep.relative, {"physics_success": False}, flags, user="triage", params_hash=None, preset=None)
    marks = studio.timeline_marks()
    assert marks.frames["quality"] == (12, 40, 41, 42, 43, 44)
    assert marks.step(12, +1, kinds=["quality"]) == 40 and marks.step(40, -1, kinds=["quality"]) == 12
    assert 12 not in marks.frames.get("flag", ())  # not a reviewer's flag


def test_an_episode_that_cannot_be_simulated_says_why(studio: Studio, sample: Path) -> None:
    # last in the module: it opens another episode. Its objects are named like no mesh the project has.
    copy = studio.folder / "unknown_objects_glove.hdf5"
    shutil.copy(sample, copy)
    with h5py.File(copy, "r+") as f:
        for k, group in enumerate(g for name, g in f["dataset/observation"].items() if name.startswith("obj")):
            group["data"].attrs["obj_name"] = f"mystery_{k}"
            group["data"].attrs["obj_id"] = f"mystery_{k}"
    studio.refresh_catalog()
    studio.open(copy.name)
    assert studio.physics_run is None and studio.ghost_pose(0) is None  # the other episode's check is not shown
    ended: list[PhysicsJob] = []
    studio.on("physics", ended.append)
    job = finished(studio.start_physics_check())
    assert isinstance(job.error, PhysicsInputError) and job.run is None and not job.cancelled
    assert str(copy) in str(job.error) and "mesh" in str(job.error)  # which file, and what was expected
    assert studio.physics_run is None and ended[-1] is job
    assert copy.name not in studio.physics_rows()
