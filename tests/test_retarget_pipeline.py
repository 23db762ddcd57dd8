"""The whole retargeting of an episode: DF-2 in, DF-2R out (reader and plain h5py), the CLI's errors, and the
GUI-facing session (background solves with cancellation, fast single frames)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from robopaint_studio.cli import main as cli_main
from robopaint_studio.episode import open_episode
from robopaint_studio.geometry import pose7_wxyz_to_matrix
from robopaint_studio.models.dexh13 import DEXH13_JOINT_NAMES
from robopaint_studio.models.frames import T_WRIST_BASE
from robopaint_studio.retarget import (
    METRICS_GROUP,
    RetargetInputError,
    RetargetParams,
    RetargetSession,
    frame_errors,
    known_object_sdfs,
    penetration,
    retarget_episode,
    write_df2r,
)

SIDES = ("right", "left")


@pytest.fixture(scope="module")
def episode(short_sample):
    with open_episode(short_sample) as ep:
        yield ep


@pytest.fixture(scope="module")
def result(episode):
    return retarget_episode(episode)


@pytest.fixture(scope="module")
def df2r(result, episode, tmp_path_factory) -> Path:
    return write_df2r(result, episode, tmp_path_factory.mktemp("out") / "episode_000000_000000_R3_S01_dh13.hdf5")


# ---------------------------------------------------------------------------------------------------------------
# the result


def test_result_both_hands_with_metrics(result, episode):
    n = episode.n_frames
    assert set(result.hands) == set(SIDES)
    assert result.preset == "bottle"  # chosen by the episode's object (bottle, cup)
    for side, h in result.hands.items():
        assert h.q.shape == (n, 16) and h.T_world_wrist.shape == (n, 4, 4)
        assert h.tactile.shape == (n, 3750) and h.tactile_layout.width == 3750
        assert h.description == f"dexh13_hand_{side}_description"
        fm = h.frame_metrics
        assert fm["tip_pos_mm"].shape == (n, 4) and fm["tip_dir_deg"].shape == (n, 4)
        for key in ("contact_error_mm", "joints_at_limits", "coupling_violation_rad", "penetration_mm"):
            assert fm[key].shape == (n,)
        assert np.isfinite(h.metrics.tip_pos_mean_mm) and np.isfinite(h.metrics.tip_dir_mean_deg)
        assert h.penetration.startswith("DexH13 taxels into bottle, cup")
        assert np.isfinite(h.metrics.penetration_max_mm)
        assert set(h.losses) >= {"tip_position", "tactile", "total"} and h.losses["total"].shape == (n,)
        lo, hi = h.q.min(axis=0), h.q.max(axis=0)
        assert np.all(lo >= -0.35 - 1e-9) and np.all(hi <= 1.57 + 1e-9)
    right = result.hands["right"]
    assert right.metrics.contact_frames > 0 and np.isfinite(right.metrics.contact_error_mean_mm)
    # the synthesised tactile is non-zero where the right glove touches the bottle
    assert np.abs(right.tactile).sum() > 0


def test_frame_errors_are_evaluate_hands_own(result, episode):
    """The workstation's cheap per-frame errors are the very figures the full evaluation reports."""
    session = RetargetSession(episode)
    solved = session.solve_episode(result.params)
    for side, h in result.hands.items():
        errors = frame_errors(session, side, solved[side], result.params)
        np.testing.assert_allclose(errors.tip_pos_mm, h.frame_metrics["tip_pos_mm"], atol=1e-9)
        np.testing.assert_allclose(errors.tip_dir_deg, h.frame_metrics["tip_dir_deg"], atol=1e-9)
        np.testing.assert_allclose(errors.contact_error_mm, h.frame_metrics["contact_error_mm"], atol=1e-9)
        assert errors.in_contact.sum(axis=1).tolist() == h.frame_metrics["contact_pairs"].tolist()


def test_penetration_known_and_unknown_objects():
    n = 3
    taxels = np.full((n, 5, 3), 1.0)  # far away
    taxels[1, 0] = [0.0, 0.0, 0.05]  # 5 cm up the bottle's axis: inside, 3.5 cm from the side wall
    T = np.tile(np.eye(4), (n, 1, 1))
    valid = np.array([True, True, False])
    sdfs = known_object_sdfs()
    combined, per_object, how = penetration(taxels, [("bottle", T, valid)], sdfs)
    assert how.startswith("DexH13 taxels into bottle")
    assert combined[0] == 0.0 and combined[1] == pytest.approx(0.035, abs=1e-6) and np.isnan(combined[2])
    combined, per_object, how = penetration(taxels, [("spoon", T, valid)], sdfs)
    assert combined is None and per_object == {} and how == "not computed: no known shape for spoon"
    combined, _, how = penetration(taxels, [("bottle", T, valid), ("spoon", T, valid)], sdfs)
    assert combined is not None and "not computed for spoon" in how
    assert penetration(taxels, [], sdfs)[2] == "not computed: no tracked object in the episode"


# ---------------------------------------------------------------------------------------------------------------
# DF-2R


def test_df2r_reads_back_with_the_reader(df2r, result, episode):
    with open_episode(df2r) as out:
        assert out.n_frames == episode.n_frames
        np.testing.assert_array_equal(out.timestamps_us, episode.timestamps_us)
        assert not [a for a in out.anomalies if a.kind != "calibration"], out.anomalies
        for side in SIDES:
            hand = out.hands[side]
            names = DEXH13_JOINT_NAMES(side)
            assert hand.joint_names == list(names)
            assert hand.description == f"dexh13_hand_{side}_description"
            np.testing.assert_allclose(hand.joints_by_name(list(names)), result.hands[side].q, atol=1e-6)
            np.testing.assert_allclose(hand.T_world_wrist(), result.hands[side].T_world_wrist, atol=1e-5)
            layout = hand.tactile_layout
            assert layout is not None and len(layout.pads) == 11 and layout.width == 3750
            assert all(p.decoded for p in layout.pads) and sum(p.taxels for p in layout.pads) == 1140
            assert layout.names == result.hands[side].tactile_layout.names
            pads = hand.tactile()
            assert sum(p.forces.shape[1] for p in pads.values()) == 1140
            np.testing.assert_allclose(hand.tactile_rows(), result.hands[side].tactile, atol=1e-6)
            act = out.action_hands[side]
            assert act.joint_names == list(names)
        assert [o.name for o in out.objects] == [o.name for o in episode.objects]
        np.testing.assert_array_equal(out.objects[0].T_world_obj(), episode.objects[0].T_world_obj())
        assert out.instruction == episode.instruction and out.audio_samplerate == episode.audio_samplerate
        assert [c.name for c in out.cameras] == [c.name for c in episode.cameras]
        for name in ("RGB_Camera0", "RGBD_0/color"):
            cam = out.camera(name)
            frame = cam.video().frame(2)
            assert frame.shape == (cam.height, cam.width, 3) and frame.dtype == np.uint8
        assert out.meta == episode.meta


def test_df2r_by_documented_paths(df2r, result, short_sample):
    n = result.n_frames
    with h5py.File(df2r, "r") as f, h5py.File(short_sample, "r") as src:
        root = f["dataset"]
        for side in SIDES:
            g = root[f"observation/{side}hand"]
            assert g.attrs["description"] == f"dexh13_hand_{side}_description"
            np.testing.assert_array_equal(g.attrs["base_tf_rel_wrist"], T_WRIST_BASE)
            joints = g["joints/data"]
            assert joints.shape == (n, 16) and joints.dtype == np.float32
            assert [x.decode() if isinstance(x, bytes) else x for x in joints.attrs["joint_names"]] == list(
                DEXH13_JOINT_NAMES(side)
            )
            pose = g["handpose/data"]
            assert pose.shape == (n, 7) and pose.attrs["order"] == "[x, y, z, qw, qx, qy, qz]"
            T = pose7_wxyz_to_matrix(pose[()])
            np.testing.assert_allclose(T, result.hands[side].T_world_wrist, atol=1e-5)
            tac = g["tactile/data"]
            assert tac.shape == (n, 3750)
            assert len(tac.attrs["sensor_names"]) == 11 and int(np.sum(tac.attrs["sensor_lengths"])) == 3750
            # action = next state; the last action repeats the last state
            a = root[f"action/{side}hand"]
            np.testing.assert_array_equal(a["joints/data"][:-1], joints[1:])
            np.testing.assert_array_equal(a["joints/data"][-1], joints[-1])
            np.testing.assert_array_equal(a["handpose/data"][:-1], pose[1:])
            assert a.attrs["description"] == g.attrs["description"]
        # carried over unchanged: clock, objects, audio, meta, cameras (payload bytes identical)
        for path in (
            "observation/aligned_timestamp",
            "observation/obj0/data",
            "observation/audio",
            "observation/image/RGB_Camera0/data",
            "observation/image/RGBD_0/color/data",
            "observation/image/RGBD_0/aligned_depth",
        ):
            np.testing.assert_array_equal(root[path][()], src["dataset"][path][()])
        assert root["observation/obj0/data"].attrs["obj_name"] == src["dataset/observation/obj0/data"].attrs["obj_name"]
        assert dict(root["meta"].attrs).keys() == dict(src["dataset/meta"].attrs).keys()
        assert root.attrs["data_id"] == src["dataset"].attrs["data_id"]
        # attributes: tool, models, parameters and their hash, preset
        attrs = root.attrs
        assert attrs["retarget_tool"] == "robopaint_studio" and attrs["retarget_preset"] == "bottle"
        assert attrs["retarget_source"] == short_sample.name
        assert json.loads(attrs["retarget_hand_models"])["right"] == "dexh13_hand_right_description"
        params = RetargetParams.from_dict(json.loads(attrs["retarget_params"]))
        assert params == result.params and params.hash() == attrs["retarget_params_hash"]
        # metrics group: per-frame arrays and per-episode attributes
        m = root[f"{METRICS_GROUP}/righthand"]
        assert m["tip_pos_mm"].shape == (n, 4) and m["penetration_mm"].shape == (n,)
        assert m["loss_total"].shape == (n,) and m["iterations"].shape == (n,)
        assert m.attrs["tip_pos_mean_mm"] == pytest.approx(result.hands["right"].metrics.tip_pos_mean_mm)
        assert m.attrs["penetration"].startswith("DexH13 taxels")


def test_df2r_linked_cameras(result, episode, tmp_path, monkeypatch):
    out = tmp_path / "elsewhere" / "linked_dh13.hdf5"
    write_df2r(result, episode, out, link_cameras=True)
    with h5py.File(out, "r") as f:
        link = f["dataset/observation/image"].get("RGB_Camera0", getlink=True)
        assert isinstance(link, h5py.ExternalLink) and not os.path.isabs(link.filename)
    assert out.stat().st_size < episode.path.stat().st_size / 2
    monkeypatch.chdir("/")  # the link resolves against the output's folder, not the working directory
    with open_episode(out) as ep:
        assert ep.camera("RGB_Camera2").video().frame(0).ndim == 3


def test_df2r_is_atomic(result, episode, tmp_path):
    out = tmp_path / "x_dh13.hdf5"

    def interrupt(stage, i, n):
        if stage == "cameras" and i == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_df2r(result, episode, out, progress=interrupt)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RetargetInputError):
        write_df2r(result, episode, episode.path)


def test_object_copy_memory_is_bounded(tmp_path):
    """HDF5 object copy of a 256 MB contiguous payload: the process grows by far less than the payload."""
    script = f"""
import resource, h5py, numpy as np
from robopaint_studio.episode.writer import copy_item
size = 256 << 20
with h5py.File({str(tmp_path / "big.h5")!r}, 'w') as f:
    ds = f.create_dataset('cam/data', shape=(size,), dtype=np.uint8)
    block = np.arange(1 << 22, dtype=np.uint8)
    for o in range(0, size, 1 << 22):
        ds[o:o + (1 << 22)] = block
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
with h5py.File({str(tmp_path / "big.h5")!r}, 'r') as s, h5py.File({str(tmp_path / "out.h5")!r}, 'w') as d:
    copy_item(s['cam'], d.create_group('image'))
    assert d['image/cam/data'].shape == (size,)
print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) // 1024)
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True)
    grown_mb = int(out.stdout.strip().splitlines()[-1])
    assert grown_mb < 48, f"peak memory grew by {grown_mb} MB copying 256 MB"


# ---------------------------------------------------------------------------------------------------------------
# CLI


@pytest.mark.parametrize(
    "extra, why",
    [
        (["--preset", "nope"], "no preset 'nope'"),
        (["--set", "nope=1"], "unknown retarget parameter 'nope'"),
        (["--set", "alpha=abc"], "alpha must be a number"),
        (["--set", "alpha"], "key=value"),
        (["--set", "beta=-2"], "beta must be >= 0"),
    ],
)
def test_cli_bad_parameters(short_sample, tmp_path, capsys, extra, why):
    out = tmp_path / "o_dh13.hdf5"
    assert cli_main(["retarget", str(short_sample), "-o", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and why in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_cli_bad_inputs(short_sample, tmp_path, capsys):
    out = tmp_path / "o_dh13.hdf5"
    junk = tmp_path / "junk_glove.hdf5"
    junk.write_bytes(b"not hdf5")
    cases = [
        [str(tmp_path / "missing.hdf5"), "-o", str(out)],
        [str(junk), "-o", str(out)],
        [str(short_sample), "-o", str(short_sample)],
        [str(short_sample), "-o", str(out), "--hand-urdf", str(tmp_path / "none.urdf")],
        [str(short_sample), "-o", str(out), "--hand-urdf", str(junk)],
    ]
    for args in cases:
        assert cli_main(["retarget", *args]) == 2, args
        err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
        assert len(err) == 1 and "Traceback" not in err[0], (args, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk_glove.hdf5"]


@pytest.mark.parametrize("damage", ["nan_joints", "zero_quaternion"])
def test_cli_retarget_of_broken_frames(short_sample, tmp_path, capsys, damage):
    """Non-finite joints or a zero-length wrist quaternion in a few frames (once a numba LinAlgError
    traceback): those frames reuse the last good frame's inputs, the run says which, the output is finite."""
    src = tmp_path / short_sample.name
    src.write_bytes(short_sample.read_bytes())
    with h5py.File(src, "r+") as f:
        if damage == "nan_joints":
            path, columns = "dataset/observation/righthand/joints/data", slice(None)
        else:
            path, columns = "dataset/observation/righthand/handpose/data", slice(3, 7)
        rows = f[path][...]
        rows[20:22, columns] = np.nan if damage == "nan_joints" else 0.0
        f[path][...] = rows
    out = tmp_path / "o_dh13.hdf5"
    assert cli_main(["retarget", str(src), "-o", str(out)]) == 0
    captured = capsys.readouterr()
    said = captured.out + captured.err
    assert "Traceback" not in said and f"20-21 (/{path})" in said and "reuse the last good frame" in said, said
    with h5py.File(out, "r") as f:
        for name in ("joints", "handpose"):
            assert np.isfinite(f[f"dataset/observation/righthand/{name}/data"][...]).all()


def test_cli_retarget_writes_and_summarises(short_sample, tmp_path, capsys):
    out = tmp_path / "o_dh13.hdf5"
    assert (
        cli_main(
            [
                "retarget",
                str(short_sample),
                "-o",
                str(out),
                "--preset",
                "cup",
                "--set",
                "smoothness=0.02",
                "--link-cameras",
            ]
        )
        == 0
    )
    captured = capsys.readouterr()
    assert "fingertip position error" in captured.out and "tactile contact error" in captured.out
    assert "\r" not in captured.err and "100%" in captured.err  # stderr is not a terminal: no redraws
    assert "physics check (right hand, bottle):" in captured.out and "contact error" in captured.out
    with h5py.File(out, "r") as f:
        params = RetargetParams.from_dict(json.loads(f["dataset"].attrs["retarget_params"]))
        assert f["dataset"].attrs["retarget_preset"] == "cup" and params.smoothness == 0.02
        assert f["dataset"].attrs["retarget_cameras"] == "external links"
        # the physics check's numbers beside the retargeting's, in the right hand's metrics
        m = f[f"dataset/{METRICS_GROUP}/righthand"]
        n = m["tip_pos_mm"].shape[0]
        assert m["physics_object_pos_dev_mm"].shape == (n,) and m["physics_contact_error_mm"].shape == (n,)
        assert m.attrs["physics_object"] == "bottle" and "physics_success" in m.attrs
        assert np.isfinite(m.attrs["object_pos_dev_max_mm"]) and m.attrs["physics_params_hash"]
        assert "physics_success" not in f[f"dataset/{METRICS_GROUP}/lefthand"].attrs  # the left hand holds nothing


def test_cli_retarget_no_physics(short_sample, tmp_path, capsys):
    out = tmp_path / "o_dh13.hdf5"
    assert cli_main(["retarget", str(short_sample), "-o", str(out), "--no-physics"]) == 0
    assert "physics check: not run (--no-physics)" in capsys.readouterr().out
    with h5py.File(out, "r") as f:
        assert "physics_object_pos_dev_mm" not in f[f"dataset/{METRICS_GROUP}/righthand"]


# ---------------------------------------------------------------------------------------------------------------
# the GUI session


@pytest.fixture(scope="module")
def session(episode):
    return RetargetSession(episode)


def test_solve_current_is_fast_and_uses_the_cache(session):
    params = RetargetParams()
    session.solve_current(5, params)  # first call (lazy setup)
    times = []
    for frame in (10, 11, 12, 30, 0):
        t0 = time.perf_counter()
        out = session.solve_current(frame, params)
        times.append(time.perf_counter() - t0)
        assert set(out) == set(SIDES) and out["right"].q.shape == (16,)
    assert np.median(times) < 0.05, times  # both hands; about 2-10 ms here
    # with the episode solved for these parameters, the cached frame comes back as is
    sols = session.solve_episode(params)
    live = session.solve_current(20, params)
    np.testing.assert_array_equal(live["right"].q, sols["right"].q[20])
    # a slider move: warm start from the neighbouring frame of the latest episode solution
    moved = session.solve_current(20, params.replace(lambda_dir=0.02))
    assert np.abs(moved["right"].q - sols["right"].q[20]).max() < 0.5
    assert moved["right"].iterations <= 20


def test_background_solve_cancel_and_supersede(session):
    slow = RetargetParams(iterations=200, tolerance=0.0, damping=0.5, smoothness=0.013)  # a distinct hash
    started = threading.Event()
    first_done = threading.Event()
    first = session.start_episode_solve(
        slow, on_progress=lambda i, n: started.set(), on_done=lambda h: first_done.set()
    )
    assert started.wait(10)
    second_progress: list[tuple[int, int]] = []
    t0 = time.perf_counter()
    second = session.start_episode_solve(
        RetargetParams(smoothness=0.011), on_progress=lambda i, n: second_progress.append((i, n))
    )
    assert first.wait(2.0) and first_done.is_set()
    assert time.perf_counter() - t0 < 1.0  # the old solve stopped promptly
    assert first.cancelled and first.error is None
    assert session.current_job is second
    assert second.wait(30) and not second.cancelled and second.error is None
    assert set(second.result) == set(SIDES) and all(s.n_solved == session.n_frames for s in second.result.values())
    assert second_progress[-1] == (2 * session.n_frames, 2 * session.n_frames)
    # cancelling a running solve directly
    third = session.start_episode_solve(slow.replace(smoothness=0.014))
    third.cancel()
    assert third.wait(2.0) and third.cancelled
    # the same parameters again: served from the cache
    t0 = time.perf_counter()
    again = session.start_episode_solve(RetargetParams(smoothness=0.011))
    assert again.wait(5) and time.perf_counter() - t0 < 0.5
    assert again.result["right"] is second.result["right"]


def test_urdfs_are_assigned_to_the_hand_they_describe(tmp_path):
    from robopaint_studio.models.kinematic_model import urdf_side, urdfs_by_side
    from robopaint_studio.paths import ASSETS_DIR

    right, left = ASSETS_DIR / "dexh13" / "dexh13_right.urdf", ASSETS_DIR / "dexh13" / "dexh13_left.urdf"
    glove_left = ASSETS_DIR / "glove" / "exoskeleton_glove_left.urdf"
    assert (urdf_side(right), urdf_side(left), urdf_side(glove_left)) == ("right", "left", "left")
    assert urdfs_by_side([left, right]) == {"left": left, "right": right}
    with pytest.raises(ValueError, match="both describe the right hand"):
        urdfs_by_side([right, right])
    anonymous = tmp_path / "hand.urdf"
    anonymous.write_text('<robot name="hand"><link name="base"/></robot>')
    assert urdfs_by_side(anonymous) == {"right": anonymous, "left": anonymous}


def test_cli_retarget_with_the_vendor_urdfs(short_sample, tmp_path, capsys):
    """The vendor's DexH13 URDFs (both hands) and right glove URDF by path; the left glove keeps ours."""
    from .vendor_data import vendor_path

    dex = [
        vendor_path("urdfs", f"dexh13_hand_{s}_description", "urdf", f"dexh13_hand_{s}_description.urdf")
        for s in ("right", "left")
    ]
    glove = vendor_path(
        "urdfs", "exoskeleton_hand_right_description", "urdf", "exoskeleton_hand_right_description.urdf"
    )
    out = tmp_path / "vendor_dh13.hdf5"
    args = [
        "retarget",
        str(short_sample),
        "-o",
        str(out),
        "--hand-urdf",
        str(dex[0]),
        "--hand-urdf",
        str(dex[1]),
        "--glove-urdf",
        str(glove),
        "--link-cameras",
    ]
    assert cli_main(args) == 0, capsys.readouterr().err
    with open_episode(out) as ep, h5py.File(out, "r") as f:
        assert f"right={dex[0]}" in f["dataset"].attrs["retarget_hand_urdf"]
        assert f"left={dex[1]}" in f["dataset"].attrs["retarget_hand_urdf"]
        assert "left" not in f["dataset"].attrs["retarget_glove_urdf"]
        for side in ("right", "left"):
            q = ep.hands[side].joints_by_name(list(DEXH13_JOINT_NAMES(side)))
            assert q.shape == (ep.n_frames, 16) and np.isfinite(q).all()
