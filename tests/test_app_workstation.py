"""The review workstation's GUI logic, driven by setting viser handle values from Python (viser runs the
callbacks synchronously), on a real viser server serving a copy of the sample episode."""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from robopaint_studio.app.panels.episodes import short_name
from robopaint_studio.app.panels.timeline import shown_slider_marks
from robopaint_studio.app.text import md_text
from tests.browser import free_port


def wait_for(predicate, *, timeout: float = 60.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture
def served(sample: Path, tmp_path: Path) -> Iterator:
    """The workstation serving a folder holding a copy of the sample (and a corrupt file beside it)."""
    from robopaint_studio.app.server import start_studio

    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    (folder / "broken_glove.hdf5").write_bytes(b"not an hdf5 file" * 10)
    running = start_studio(folder / sample.name, port=free_port(), user="tester")
    try:
        yield running
    finally:
        running.stop()


def test_serve_refuses_a_remote_host_without_the_flag(tmp_path: Path) -> None:
    from robopaint_studio.app.server import is_loopback, start_studio

    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.20")
    with pytest.raises(PermissionError, match="--allow-remote"):
        start_studio(tmp_path, host="0.0.0.0", port=free_port())


def test_opens_the_episode_and_renders_the_first_frame(served) -> None:
    ws = served.workstation
    ep = ws.studio.current
    assert ep is not None and ep.relative.endswith("_glove.hdf5")
    assert ws.timeline.frame.max == ep.n_frames - 1
    view = ws.last_view
    assert view is not None and view.frame == 0
    # the grid: up to 4 colour streams, thumbnails no wider than 640 px
    assert 1 <= len(view.images) <= 4 and all(img.shape[1] <= 640 for img in view.images.values())
    assert set(ws.camera_view_images) == set(view.images)
    # the episode list knows both files; the broken one is listed as unreadable, not an error
    assert ws.catalog_ready.wait(60)
    entries = {e.path: e for e in ws.studio.entries}
    assert entries["broken_glove.hdf5"].error and entries[ep.relative].error is None
    table = ws.episodes.table.content
    assert "unreadable" in table and md_text(short_name(ep.relative)) in table
    assert served.url.startswith("http://localhost:")


def test_scrubbing_moves_the_hands_and_images(served) -> None:
    ws = served.workstation
    first = ws.last_view
    boxes = ws.scene.hand_boxes[("glove", "right")]
    before = np.array(boxes.batched_positions)
    ws.timeline.frame.value = 60
    assert ws.flush(30)
    view = ws.last_view
    assert view.frame == 60 and ws.studio.frame == 60
    assert np.abs(np.array(boxes.batched_positions) - before).max() > 1e-3  # the glove moved
    name = next(iter(view.images))
    assert np.abs(view.images[name].astype(int) - first.images[name].astype(int)).mean() > 0.5
    assert "frame 60" in ws.timeline.time_label.content
    ws.timeline.forward.value = True  # a button press
    assert ws.flush(30) and ws.studio.frame == 61


def test_a_parameter_edit_resolves_the_frame_and_the_episode(served) -> None:
    ws = served.workstation
    studio = ws.studio
    wait_for(lambda: studio.job is not None and studio.job.done, what="the first episode solve")
    ws.timeline.frame.value = 80
    assert ws.flush(30)
    q_before = ws.last_view.solution["right"].q.copy()
    hash_before = studio.params.hash()
    ws.tuning.fields["tactile_weight"].value = 0.0  # the slider: drop the tactile term
    assert studio.params.tactile_weight == 0.0 and studio.params.hash() != hash_before
    assert ws.flush(30)
    assert np.abs(ws.last_view.solution["right"].q - q_before).max() > 1e-4
    wait_for(lambda: studio.job.done and studio.job.params_hash == studio.params.hash(), what="the re-solve")
    wait_for(lambda: studio.series is not None and studio.series.params_hash == studio.params.hash(), what="plots")
    assert ws.tuning.progress.value == pytest.approx(100.0)
    assert "Episode solved" in ws.tuning.status.content
    # the plots got the per-frame series
    data = ws.tuning.plot_error.data
    assert len(data[0]) == studio.current.n_frames and np.isfinite(data[1]).sum() > 10


def test_presets_save_and_load_through_the_panel(served) -> None:
    ws = served.workstation
    ws.tuning.fields["lambda_dir"].value = 0.05
    ws.tuning.preset_name.value = "bottle_test"
    ws.tuning.save_preset.value = True
    assert "bottle_test" in ws.tuning.preset.options and "Saved preset" in ws.tuning.status.content
    ws.tuning.reset.value = True
    assert ws.studio.params.lambda_dir != 0.05 and ws.tuning.fields["lambda_dir"].value != 0.05
    ws.tuning.preset.value = "bottle_test"
    ws.tuning.load_preset.value = True
    assert ws.studio.params.lambda_dir == 0.05 and ws.tuning.fields["lambda_dir"].value == 0.05


def test_review_actions_are_stored_with_who_and_params(served) -> None:
    from robopaint_studio.review.store import ReviewStore

    ws = served.workstation
    rel = ws.studio.current.relative
    ws.review.approve.value = True
    ws.review.tag.value = "good grasp"
    ws.review.add_tag.value = True
    ws.review.notes.value = "thumb slightly off at the lift"
    ws.review.save_notes.value = True
    ws.timeline.frame.value = 30
    ws.review.flag_label.value = "thumb"
    ws.review.flag.value = True
    assert "approved" in ws.review.status.content and "frame 30: thumb" in ws.review.flags.content
    # a second connection (another process would see the same) reads it back
    with ReviewStore.open(ws.studio.folder) as other:
        review = other.get(rel)
    assert review.status == "approved" and review.updated_by == "tester"
    assert review.status_params_hash == ws.studio.params.hash()
    assert review.tags == {"good grasp"} and review.notes.startswith("thumb")
    assert [(f.frame, f.label) for f in review.flags] == [(30, "thumb")]
    # jump to the next flagged frame from the start
    ws.timeline.frame.value = 0
    ws.timeline.next_flag.value = True
    assert ws.studio.frame == 30 and ws.timeline.frame.value == 30
    # the status filter of the browser
    assert ws.catalog_ready.wait(60)
    ws.episodes.status_filter.value = "approved"
    assert ws.episodes.episode.options == (rel,)
    ws.episodes.status_filter.value = "rejected"
    assert ws.episodes.episode.options == ("(none)",)


def test_camera_edits_go_to_the_sidecar_not_the_source(served) -> None:
    from robopaint_studio.review.sidecar import EpisodeSidecar, sidecar_path_for

    ws = served.workstation
    ep = ws.studio.current
    source_bytes = ep.path.read_bytes()
    name = ws.cameras.camera.options[0]
    T0 = ws.studio.camera(name).T_world_cam.copy()
    ws.cameras.camera.value = name
    x, y, z = ws.cameras.position.value
    ws.cameras.position.value = (x + 0.05, y, z)
    ws.cameras.apply.value = True
    assert ws.flush(30)
    moved = ws.studio.camera(name)
    assert moved.edited and moved.T_world_cam[0, 3] == pytest.approx(T0[0, 3] + 0.05, abs=1e-6)
    assert np.allclose(ws.scene.frustums[name].position, moved.T_world_cam[:3, 3])
    saved = EpisodeSidecar.load(ep.path)
    assert np.allclose(saved.camera_pose(name), moved.T_world_cam)
    # a virtual view: listed, drawn (overlays on a blank canvas) and saved
    ws.studio.add_view("top_view", T_world_cam=T0, K=ws.studio.camera(name).K, width=640, height=400)
    assert "top_view" in ws.cameras.camera.options
    assert "top_view" in ws.scene.frustums
    ws.cameras.shown["top_view"].value = True
    assert ws.flush(30) and "top_view" in ws.last_view.images
    ws.cameras.camera.value = name
    ws.cameras.reset.value = True
    assert not ws.studio.camera(name).edited
    assert sidecar_path_for(ep.path).exists() and ep.path.read_bytes() == source_bytes


def test_overlay_toggles_change_the_images(served) -> None:
    ws = served.workstation
    assert ws.flush(30)
    name = next(iter(ws.last_view.images))
    with_overlays = ws.last_view.images[name].copy()
    for box in ws.cameras.layers.values():
        box.value = False
    assert ws.flush(30)
    bare = ws.last_view.images[name]
    assert not ws.studio.layers.glove_skeleton
    assert np.abs(bare.astype(int) - with_overlays.astype(int)).sum() > 0


def test_bad_actions_are_reported_and_the_server_keeps_running(served) -> None:
    ws = served.workstation
    ws.open_episode_async("../../etc/passwd").join(10)
    ws.open_episode_async("broken_glove.hdf5").join(10)
    assert any("PermissionError" in e for e in ws.errors) and len(ws.errors) >= 2
    assert ws.studio.current is not None  # the sample stays open
    ws.timeline.frame.value = 10
    assert ws.flush(30) and ws.last_view.frame == 10


def test_the_robot_replays_the_episode_and_its_base_moves(served) -> None:
    from robopaint_studio.review.sidecar import EpisodeSidecar

    ws = served.workstation
    studio = ws.studio
    wait_for(lambda: studio.robot is not None and ws.robot_view is not None, timeout=120, what="the arm IK")
    pb = studio.robot
    assert pb.n_frames == studio.current.n_frames and pb.arm.reachable.mean() > 0.8
    assert "frames out of reach" in ws.robot.reach.content
    # scrubbing poses the arm in 3D from MuJoCo's kinematics
    ws.timeline.frame.value = 100
    assert ws.flush(30)
    g = ws.robot_view.geoms[0]
    np.testing.assert_allclose(np.asarray(ws.robot_view.handles[0].position), pb.scene.data.geom_xpos[g], atol=1e-6)
    # move the base 10 cm along x: saved in the sidecar, the arm re-solved on the new scene
    T = pb.scene.T_world_robotbase.copy()
    T[0, 3] += 0.1
    ws.set_robot_base(T).join(120)
    assert studio.robot is not pb and np.allclose(studio.robot.scene.T_world_robotbase, T)
    np.testing.assert_allclose(EpisodeSidecar.load(studio.current.path).T_world_robotbase, T)
    wait_for(lambda: ws.robot_view.scene is studio.robot.scene, what="the robot view on the new scene")
    # next out-of-reach frame (if any) lands on an unreachable one
    ws.robot.next_unreachable.value = True
    bad = ~studio.robot.arm.reachable
    assert (not bad.any()) or bad[studio.frame]


def test_the_painted_preview_follows_the_timeline(served) -> None:

    ws = served.workstation
    studio = ws.studio
    # settled: the arm solved for the current parameters and shown, no episode solve still running
    wait_for(
        lambda: (
            studio.robot is not None
            and ws.robot_view is not None
            and ws.robot_view.scene is studio.robot.scene
            and (studio.job is None or studio.job.done)
        ),
        timeout=120,
        what="the arm IK",
    )
    assert ws.flush(60)
    playback = studio.robot
    name = ws.preview_camera.value
    assert name in {c.name for c in studio.cameras()}
    frames = (40, 120)
    # the two frames pose the robot differently, else the comparison below means nothing
    assert np.abs(playback.T_world_wrist[frames[0]] - playback.T_world_wrist[frames[1]]).max() > 0.01
    paints = []
    for frame in frames:
        ws.timeline.frame.value = frame
        assert ws.flush(60), f"frame {frame} not rendered"
        assert "painted in" in ws.preview_status.content and f"frame {frame}:" in ws.preview_status.content, (
            ws.preview_status.content,
            ws.errors,
        )
        assert ws.last_paint is not None
        paints.append(ws.last_paint.copy())
    first, second = paints
    assert ws.painter is not None
    plate = ws.painter.background(studio.camera(name).scaled(studio.max_width))
    robot_px = [float((np.abs(p.astype(int) - plate.astype(int)).sum(-1) > 0).mean()) for p in paints]
    assert min(robot_px) > 0.01, f"the robot covers {robot_px} of {name}'s painted frames {frames}"
    assert first.shape == second.shape and np.abs(first.astype(int) - second.astype(int)).mean() > 0.2, robot_px


def test_export_from_the_gui(served) -> None:
    import json

    ws = served.workstation
    ws.review.approve.value = True
    ws.episodes.export_format.value = "both"
    ws.episodes.export_dir.value = "exported"
    thread = ws.export_async()
    assert thread is not None
    seen = set()
    while thread.is_alive():  # the bar moves while an episode is worked on
        seen.add(ws.episodes.export_progress.value)
        time.sleep(0.05)
    report = ws.last_export
    assert report is not None and not report.failed and list(report.episodes.values()) == ["exported"]
    assert "1 exported" in ws.episodes.export_status.content and ws.episodes.export_progress.value == 100.0
    assert len({v for v in seen if 0 < v < 100}) >= 3
    files = list((ws.studio.folder / "exported" / "df2r").glob("*_dh13.hdf5"))
    assert len(files) == 1
    # the LeRobot dataset: the cameras shown (two), painted in worker processes spawned from the server
    info = json.loads((ws.studio.folder / "exported" / "lerobot" / "meta" / "info.json").read_text())
    shown = [c.replace("/", "_") for c in ws.studio.cameras_shown[:2]]
    assert [k for k in info["features"] if k.startswith("observation.images.")] == [
        f"observation.images.{c}" for c in shown
    ] and len(shown) == 2
    import h5py

    with h5py.File(files[0]) as f:
        assert json.loads(f.get("dataset", f).attrs["review_record"])["updated_by"] == "tester"
    ws.episodes.export_dir.value = "../outside"
    assert ws.export_async() is None and "plain folder name" in ws.episodes.export_status.content


def test_anomalies_are_one_list_listed_marked_and_jumped_to(served) -> None:
    """The Episodes table counts what ``inspect`` finds (it showed 0 while inspect found 2); the Review tab lists
    them with jump-to-frame, and their frames are marks on the timeline with previous / next."""
    from robopaint_studio.episode import open_episode
    from robopaint_studio.episode.inspect import inspect_episode

    ws = served.workstation
    ep = ws.studio.current
    with open_episode(ep.path) as episode:
        expected = inspect_episode(episode, check_video=False).anomalies
    assert len(expected) >= 2 and {a.kind for a in expected} >= {"stuck_pad", "invalid_object"}
    assert ws.catalog_ready.wait(60)
    ws.refresh_episode_list()
    entry = next(e for e in ws.studio.entries if e.path == ep.relative)
    assert entry.anomalies == len(expected) == len(ep.anomalies)
    row = next(line for line in ws.episodes.table.content.splitlines() if md_text(short_name(ep.relative)) in line)
    assert f" · {len(expected)} anomalies" in row, row
    assert f"**{len(expected)} anomalies**" in ws.review.anomalies.content
    assert f"[{md_text('stuck_pad')}]" in ws.review.anomalies.content
    invalid = next(a for a in expected if a.kind == "invalid_object")
    key = next(k for k in ws.review.anomaly.options if "invalid_object" in k)
    ws.review.anomaly.value = key
    ws.review.goto_anomaly.value = True
    assert ws.studio.frame == invalid.frames[0] and ws.timeline.frame.value == invalid.frames[0]
    # the anomaly frames are timeline marks ("A"), stepped through with previous / next mark
    marks = dict(shown_slider_marks(ws.timeline.frame))
    assert "A" in marks.get(invalid.frames[0], ""), marks
    assert "A anomaly" in ws.timeline.marks.content
    marked = ws.studio.timeline_marks().every()
    assert set(invalid.frames) <= set(marked)
    ws.set_frame(invalid.frames[0])
    ws.timeline.next_mark.value = True
    assert ws.studio.frame == invalid.frames[1]  # consecutive invalid frames: each is a mark
    ws.timeline.previous_mark.value = True
    assert ws.studio.frame == invalid.frames[0]


def test_flags_land_on_the_frame_typed_and_are_marked(served) -> None:
    ws = served.workstation
    ws.review.flag_frame.value = 65  # typed into the Review tab's frame field
    assert ws.studio.frame == 65 and ws.timeline.frame.value == 65
    ws.review.flag_label.value = "grip"
    ws.review.flag.value = True
    assert [(f.frame, f.label) for f in ws.studio.review().flags] == [(65, "grip")]
    assert "F flagged" in ws.timeline.marks.content
    ws.timeline.frame.value = 12  # the field follows the timeline
    assert int(ws.review.flag_frame.value) == 12


def test_review_tab_names_the_episode_and_keeps_the_decision_apart_from_edits(served) -> None:
    from robopaint_studio.review.store import ReviewStore

    ws = served.workstation
    ep = ws.studio.current
    assert md_text(ep.relative) in ws.review.episode.content
    ws.review.needs_work.value = True
    with ReviewStore.open(ws.studio.folder) as store:
        decided = store.get(ep.relative)
    assert decided.status == "needs_work" and decided.status_params == ws.studio.params.to_dict()
    assert decided.status_preset == ws.studio.preset_label()
    time.sleep(0.01)
    ws.review.tag.value = "later"
    ws.review.add_tag.value = True
    status = ws.review.status.content
    assert f"**{md_text('needs_work')}** by tester at" in status
    assert "last edit by tester at" in status
    with ReviewStore.open(ws.studio.folder) as store:
        review = store.get(ep.relative)
    assert review.status_at == decided.status_at and review.updated_at > review.status_at


def test_next_unreviewed_goes_through_the_folder(served) -> None:
    ws = served.workstation
    folder = ws.studio.folder
    first = ws.studio.current.relative
    for name in ("episode_000001_000000_R3_S01_glove.hdf5", "episode_000002_000000_R3_S01_glove.hdf5"):
        shutil.copy(folder / first, folder / name)
    ws.rescan()
    ws.set_status("rejected")  # the open one is done: next goes to the following unreviewed file
    opened = ws.open_next_unreviewed()
    assert opened is not None
    opened.join(120)
    assert ws.studio.current.relative == "episode_000001_000000_R3_S01_glove.hdf5"
    ws.set_status("approved")
    ws.open_next_unreviewed().join(120)
    assert ws.studio.current.relative == "episode_000002_000000_R3_S01_glove.hdf5"


def test_the_broken_file_shows_its_full_error(served) -> None:
    ws = served.workstation
    assert ws.catalog_ready.wait(60)
    ws.refresh_episode_list()
    entry = next(e for e in ws.studio.entries if e.path == "broken_glove.hdf5")
    assert len(entry.error) > 40
    ws.episodes.episode.value = "broken_glove.hdf5"
    assert "cannot be opened" in ws.episodes.details.content
    assert entry.error[-30:] in ws.episodes.details.content  # whole, not cut at 80 characters


def test_export_plan_is_shown_before_it_starts(served) -> None:
    ws = served.workstation
    ws.set_status("approved")
    ws.show_export_plan_async().join(120)
    plan = ws.last_plan
    assert [e.path for e in plan.episodes] == [ws.studio.current.relative]
    assert plan.episodes[0].params_hash == ws.studio.params.hash()
    text = ws.episodes.export_status.content
    assert "Will export 1 of 1" in text and ws.studio.params.hash() in text and "views" in text


def _roll_cameras(path: Path, *, degrees: tuple[float, float] = (10.0, 20.0), seed: int = 3) -> None:
    """Roll every camera of an episode file about its optical axis (as a hand-placed camera is): the rig's
    level-horizon cue then no longer decides the extrinsics convention, and the probe says so."""
    import h5py
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    with h5py.File(path, "r+") as f:
        names: list[str] = []
        f.visit(lambda n: names.append(n) if n.endswith("extrinsics") else None)
        for name in names:
            roll = np.eye(4)
            angle = rng.uniform(*degrees) * rng.choice([-1.0, 1.0])
            roll[:3, :3] = Rotation.from_euler("z", angle, degrees=True).as_matrix()
            f[name][...] = f[name][()] @ roll  # T_world_cam @ T_cam_rolled


def test_an_unclear_camera_convention_is_shown_and_chosen_in_one_click(sample: Path, tmp_path: Path) -> None:
    from robopaint_studio.app.server import start_studio
    from robopaint_studio.review.sidecar import EpisodeSidecar

    folder = tmp_path / "episodes"
    folder.mkdir()
    path = folder / sample.name
    shutil.copy(sample, path)
    _roll_cameras(path)
    running = start_studio(path, port=free_port(), user="tester")
    try:
        ws = running.workstation
        state = ws.studio.extrinsics_state()
        assert state.source == "probe" and state.doubtful and "UNCLEAR" in state.detail
        assert ws.banner.visible and ws.banner_choice.visible and "Check the camera convention" in ws.banner.content
        assert "UNCLEAR" in ws.cameras.convention_info.content
        ws.banner_choice.value = "T_world_cam"  # the one click
        assert EpisodeSidecar.load(path).extrinsics_convention == "T_world_cam"
        assert not ws.banner.visible and ws.cameras.convention.value == "T_world_cam"
        assert ws.studio.extrinsics_state() == ("T_world_cam", "sidecar", ws.studio.extrinsics_state().detail, False)
    finally:
        running.stop()
    running = start_studio(path, port=free_port(), user="tester")  # the choice is kept with the episode
    try:
        assert not running.workstation.banner.visible
        assert running.workstation.studio.current.episode.extrinsics_convention == "T_world_cam"
    finally:
        running.stop()
