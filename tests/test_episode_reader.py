"""The DF-2 reader on hand-made files: good ones, aliases, and malformed ones."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from robopaint_studio.episode import EpisodeError, open_episode
from robopaint_studio.episode.inspect import format_report, inspect_episode
from robopaint_studio.geometry import invert_transform

from .df2_factory import PAD_TAXELS, N, rgb_camera_pose, wrist_positions, write_tiny_episode


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    return write_tiny_episode(tmp_path_factory.mktemp("tiny") / "episode_000001_120000_R1_S01_glove.hdf5")


def _copy(src: Path, tmp_path: Path, name: str = "copy_glove.hdf5") -> Path:
    dst = tmp_path / name
    shutil.copy(src, dst)
    return dst


def _kinds(episode_or_report) -> set[str]:
    return {a.kind for a in episode_or_report.anomalies}


def test_reads_hands_objects_cameras(tiny):
    with open_episode(tiny) as ep:
        assert ep.n_frames == N
        assert ep.stem == "episode_000001_120000_R1_S01_glove"
        assert pytest.approx(ep.fps, rel=1e-3) == 30.0
        right = ep.hands["right"]
        assert len(right.joint_names) == 29 and right.joint_names[:5] == ["J1J", "J2J", "J3J", "J4J", "M1J"]
        T = right.T_world_wrist()
        assert T.shape == (N, 4, 4)
        np.testing.assert_allclose(T[:, :3, 3], wrist_positions(), atol=1e-6)
        # by-name access follows names, not positions
        raw = right.joints()
        np.testing.assert_allclose(right.joints_by_name(["X1J"])[:, 0], raw[:, right.joint_names.index("X1J")])
        with pytest.raises(EpisodeError, match=r"righthand/joints/data: expected the right hand's joints NOPE"):
            right.joints_by_name(["NOPE"])
        # action = next observation state
        np.testing.assert_allclose(ep.action_hands["right"].joints()[:-1], raw[1:])
        # tactile 30 + 3N layout decoded into taxels
        layout = right.tactile_layout
        assert layout is not None and layout.width == 3465
        assert {p.name: p.taxels for p in layout.pads} == PAD_TAXELS
        pads = right.tactile(slice(0, 4))
        assert pads["M6L"].forces.shape == (4, 116, 3) and pads["M6L"].total.shape == (4,)
        obj = ep.objects[0]
        assert (obj.name, obj.object_id) == ("bottle", "7")
        assert obj.valid().tolist() == [i not in (5, 6, 7) for i in range(N)]
        names = [c.name for c in ep.cameras]
        assert names == ["RGB_Camera3", "RGBD_0/color", "RGBD_0/left", "RGBD_0/right"]
        rgb = ep.camera("RGB_Camera3")
        assert (rgb.width, rgb.height, rgb.kind) == (64, 48, "rgb")
        assert rgb.dist.shape == (8,)
        left = ep.camera("RGBD_0/left")
        np.testing.assert_allclose(left.camera().T_world_cam[:3, 3], [-0.03, 0, 0], atol=1e-9)
        assert ep.instruction == "把水倒进杯子里"
        assert ep.meta["task_name"] == "倒水" and ep.meta["vendor"] == "paxini"
        assert ep.audio_samplerate == 16000 and ep.audio().shape == (1600,)
        depth = ep.aligned_depth("RGBD_0", frames=[0, 3])
        assert depth.shape == (2, 48, 64) and np.allclose(depth, 0.8)


def test_alignment_separate_clocks(tiny):
    with open_episode(tiny) as ep:
        rgb = ep.camera("RGB_Camera3")
        al = rgb.alignment()
        # RGB clock: 40 Hz starting 200 ms earlier -> offset -200 ms, residual at most half a period.
        assert al.offset_us == -200_000
        assert al.max_abs_residual_us <= 12_500
        ts = rgb.timestamps_us
        np.testing.assert_array_equal(al.residual_us, ts[al.frame] - ep.timestamps_us)
        # brute force nearest
        brute = np.abs(ts[None, :] - ep.timestamps_us[:, None]).argmin(axis=1)
        np.testing.assert_array_equal(np.abs(ts[al.frame] - ep.timestamps_us),
                                      np.abs(ts[brute] - ep.timestamps_us))
        eye = ep.camera("RGBD_0/right").alignment()
        assert eye.offset_us == 3000 and np.all(eye.residual_us == 3000)


@pytest.mark.parametrize("convention", ["T_world_cam", "T_cam_world"])
def test_extrinsics_probe_both_directions(tmp_path, convention):
    path = write_tiny_episode(tmp_path / f"{convention}_glove.hdf5", extrinsics_convention=convention)
    with open_episode(path) as ep:
        probe = ep.extrinsics_probe
        assert probe.chosen == convention and probe.decisive, probe.describe()
        np.testing.assert_allclose(ep.camera("RGB_Camera3").camera().T_world_cam, rgb_camera_pose(), atol=1e-9)
        other = "T_cam_world" if convention == "T_world_cam" else "T_world_cam"
        np.testing.assert_allclose(ep.camera("RGB_Camera3").camera(other).T_world_cam,
                                   invert_transform(rgb_camera_pose()), atol=1e-9)
    with open_episode(path, extrinsics="T_world_cam") as ep:
        assert ep.extrinsics_probe is None and ep.extrinsics_convention == "T_world_cam"


def test_name_aliases(tmp_path):
    path = write_tiny_episode(tmp_path / "alias_glove.hdf5", flat_root=True, rgbd_name="RGBD_Camera0",
                              inner_name="inner_extrinsics")
    with h5py.File(path, "a") as f:
        img = f["observation/image/RGB_Camera3"]
        img.move("timestamp", "timestamps")
        img.move("extrinsics", "extrinsic")
    with open_episode(path) as ep:
        assert [c.name for c in ep.cameras][:2] == ["RGB_Camera3", "RGBD_Camera0/color"]
        assert ep.camera("RGB_Camera3").timestamps_us.size == 40
        assert ep.camera("RGB_Camera3").extrinsics is not None
        np.testing.assert_allclose(ep.camera("RGBD_Camera0/left").T_color_stream[0, 3], -0.03)
        assert "missing" not in _kinds(ep), [str(a) for a in ep.anomalies]


def test_missing_observation_is_a_clear_error(tmp_path):
    path = tmp_path / "empty_glove.hdf5"
    with h5py.File(path, "w") as f:
        f.create_group("dataset/meta")
    with pytest.raises(EpisodeError) as err:
        open_episode(path)
    assert err.value.h5path == "/dataset/observation" and str(path) in str(err.value)


def test_missing_clock_and_groups(tiny, tmp_path):
    path = _copy(tiny, tmp_path)
    with h5py.File(path, "a") as f:
        del f["dataset/observation/lefthand"]
        del f["dataset/observation/righthand/tactile"]
    with open_episode(path) as ep:
        assert "left" not in ep.hands
        where = {a.where for a in ep.anomalies}
        assert "/dataset/observation/lefthand" in where
        assert "/dataset/observation/righthand/tactile/data" in where
        with pytest.raises(EpisodeError, match="tactile"):
            ep.hands["right"].tactile()
    with h5py.File(path, "a") as f:
        del f["dataset/observation/aligned_timestamp"]
    with pytest.raises(EpisodeError) as err:
        open_episode(path)
    assert err.value.h5path == "/dataset/observation/aligned_timestamp"


def test_wrong_widths(tiny, tmp_path):
    path = _copy(tiny, tmp_path)
    with h5py.File(path, "a") as f:
        hp = "dataset/observation/righthand/handpose/data"
        data = f[hp][:, :6]
        del f[hp]
        f.create_dataset(hp, data=data)
        tac = f["dataset/observation/lefthand/tactile/data"]
        lengths = tac.attrs["sensor_lengths"].copy()
        lengths[0] += 1  # no longer sums to the width
        tac.attrs["sensor_lengths"] = lengths
        obj = "dataset/observation/obj0/data"
        rows = f[obj][:, :16]
        del f[obj]
        f.create_dataset(obj, data=rows)
    with open_episode(path) as ep:
        messages = [str(a) for a in ep.anomalies]
        assert any("righthand/handpose/data" in m and "(20, 7)" in m for m in messages), messages
        assert any("lefthand/tactile/data" in m and "sensor_lengths" in m for m in messages), messages
        assert any("obj0/data" in m and "(20, 17)" in m for m in messages), messages
        assert ep.objects == [] and ep.hands["left"].tactile_layout is None
        with pytest.raises(EpisodeError, match=r"handpose/data: expected an \(n, 7\)"):
            ep.hands["right"].T_world_wrist()


def test_tactile_widths_that_do_not_fit_fall_back_to_totals(tiny, tmp_path):
    path = _copy(tiny, tmp_path)
    with h5py.File(path, "a") as f:
        tac = f["dataset/observation/righthand/tactile/data"]
        lengths = tac.attrs["sensor_lengths"].copy()
        lengths[0] -= 1  # palm_sensor1 218 wide: not 30 + 3N
        lengths[1] += 1
        tac.attrs["sensor_lengths"] = lengths
        rows = tac[:2]
    with open_episode(path) as ep:
        hand = ep.hands["right"]
        assert hand.tactile_layout.pad("palm_sensor1").taxels is None
        assert hand.tactile_layout.pad("J32L").taxels is None
        pads = hand.tactile(slice(0, 2))
        assert pads["palm_sensor1"].forces is None
        np.testing.assert_allclose(pads["palm_sensor1"].total, rows[:, :218].sum(axis=1), rtol=1e-5)
        assert pads["M6L"].forces is not None
        assert any(a.kind == "tactile" and "palm_sensor1" in a.message for a in ep.anomalies)


def test_nan_poses_and_invalid_objects_reported(tiny, tmp_path):
    path = _copy(tiny, tmp_path)
    with h5py.File(path, "a") as f:
        f["dataset/observation/righthand/handpose/data"][3:6] = np.nan
    with open_episode(path) as ep:
        T = ep.hands["right"].T_world_wrist()
        assert np.isnan(T[3:6, :3]).all() and np.isfinite(T[6]).all()
        report = inspect_episode(ep)
    nan = [a for a in report.anomalies if a.kind == "nan_pose"]
    assert len(nan) == 1 and nan[0].frames == (3, 4, 5) and "3-5" in nan[0].message
    inv = [a for a in report.anomalies if a.kind == "invalid_object"]
    assert inv and inv[0].frames == (5, 6, 7) and "bottle" in inv[0].message


def test_zero_length_quaternion_is_a_nan_pose(tiny, tmp_path):
    """An all-zero wrist quaternion is finite but no rotation: the reader gives NaN rotations there, and
    the anomaly names those frames (it once passed as a good pose)."""
    path = _copy(tiny, tmp_path)
    with h5py.File(path, "a") as f:
        f["dataset/observation/righthand/handpose/data"][7:9, 3:7] = 0.0
    with open_episode(path) as ep:
        assert not np.isfinite(ep.hands["right"].T_world_wrist()[7:9]).all()
        report = inspect_episode(ep)
    bad = [a for a in report.anomalies if a.kind == "nan_pose"]
    assert len(bad) == 1 and bad[0].frames == (7, 8) and "zero length" in bad[0].message


def test_stuck_pad_reported(tiny, tmp_path):
    path = _copy(tiny, tmp_path)
    with h5py.File(path, "a") as f:
        tac = f["dataset/observation/righthand/tactile/data"]
        off = sum(tac.attrs["sensor_lengths"][:13])  # X22L
        tac[:, off : off + 195] = 0.25
    with open_episode(path) as ep:
        report = inspect_episode(ep)
    stuck = [a for a in report.anomalies if a.kind == "stuck_pad"]
    assert [a.where.split(":")[-1] for a in stuck] == ["X22L"]


def test_garbage_video_payload_opens_and_is_reported(tiny, tmp_path):
    path = _copy(tiny, tmp_path)
    with h5py.File(path, "a") as f:
        del f["dataset/observation/image/RGB_Camera3/data"]
        f["dataset/observation/image/RGB_Camera3/data"] = np.random.default_rng(0).integers(0, 255, 5000, np.uint8)
    with open_episode(path) as ep:
        report = inspect_episode(ep)
        # the other cameras still decode
        assert ep.camera("RGBD_0/color").video().frame(3).shape == (48, 64, 3)
    video = [a for a in report.anomalies if a.kind == "video"]
    assert len(video) == 1 and "RGB_Camera3" in video[0].where
    assert "RGB_Camera3" in format_report(report)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "robopaint_studio.cli", *args], capture_output=True, text=True,
                          timeout=120)


def test_cli_truncated_file_is_one_clear_line(tiny, tmp_path):
    path = tmp_path / "truncated_glove.hdf5"
    data = tiny.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    result = _cli("inspect", str(path))
    assert result.returncode != 0
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "expected" in lines[0], result.stderr


def test_cli_not_hdf5_and_missing(tmp_path):
    bad = tmp_path / "notes_glove.hdf5"
    bad.write_text("not an hdf5 file")
    for target in (bad, tmp_path / "absent_glove.hdf5"):
        result = _cli("inspect", str(target))
        assert result.returncode == 2 and "Traceback" not in result.stderr
        assert str(target) in result.stderr and ": /: expected" in result.stderr


def test_cli_inspect_summary(tiny):
    result = _cli("inspect", str(tiny))
    assert result.returncode == 0, result.stderr
    out = result.stdout
    for needle in ("Frames    20", "RGB_Camera3", "hevc", "matroska", "RGBD_0/left", "bottle", "T_world_cam",
                   "invalid_object"):
        assert needle in out, out


def test_probe_horizon_cue_breaks_in_view_ties():
    """Cameras all at RGBD_0's distance from the workspace: the in-view cue cannot tell, the upright-rig cue can."""
    from robopaint_studio.episode.conventions import ProbeCamera, probe_extrinsics
    from robopaint_studio.geometry import look_at

    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    target = np.array([0.0, 0.0, 0.8])
    rng = np.random.default_rng(3)
    points = target + rng.uniform(-0.1, 0.1, size=(50, 3))
    cams = []
    # cameras around the workspace at different heights (a ring at one height would fool this cue too)
    for k, (angle, height) in enumerate(zip(np.linspace(0.4, 2.4, 5), [0.2, 0.6, 0.35, 0.8, 0.5], strict=True)):
        eye = target + 0.8 * np.array([np.sin(angle), -height, -np.cos(angle)]) / np.linalg.norm([1, height])
        T = look_at(eye=eye, target=target, up=[0, -1, 0])
        for convention, stored in (("T_world_cam", T), ("T_cam_world", invert_transform(T))):
            cams.append((convention, ProbeCamera(f"cam{k}", stored, K, np.zeros(5), 640, 480)))
    for convention in ("T_world_cam", "T_cam_world"):
        probe = probe_extrinsics([c for conv, c in cams if conv == convention], points)
        assert probe.chosen == convention and probe.decisive, probe.describe()
        assert probe.decided_by == "horizon"


def test_reads_df2r_robot_hand_layout(tmp_path):
    """DF-2R: robot-hand joints seen 17 wide with a leading empty name, 11 tactile pads 3750 wide."""
    from robopaint_studio.episode.writer import write_hand

    path = tmp_path / "episode_000001_120000_R1_S01_dh13.hdf5"
    n = 6
    names = [""] + [f"right_{f}_joint_{i}" for f in ("index", "middle", "ring", "thumb") for i in range(4)]
    pads = [f"right_{f}_tactile_link_{i}" for f in ("index", "middle", "ring") for i in range(3)]
    pads += ["right_thumb_tactile_link_0", "right_thumb_tactile_link_1"]
    taxels = [100, 110, 120, 100, 110, 120, 100, 110, 120, 25, 125]
    assert sum(taxels) == 1140
    with h5py.File(path, "w") as f:
        obs = f.create_group("dataset/observation")
        obs.create_dataset("aligned_timestamp", data=np.arange(n, dtype=np.int64) * 33_333)
        joints = np.zeros((n, 17))
        joints[:, 1:] = np.linspace(0, 1, 16)
        pose = np.tile([0, 0, 0.8, 1, 0, 0, 0], (n, 1))
        write_hand(obs.create_group("righthand"), joints=joints, joint_names=names, handpose=pose,
                   description="dexh13_hand_right_description", tactile=np.ones((n, 3750)),
                   sensor_names=pads, sensor_lengths=[30 + 3 * t for t in taxels])
    with open_episode(path) as ep:
        hand = ep.hands["right"]
        assert hand.description == "dexh13_hand_right_description"
        assert hand.joints().shape == (n, 17)
        q = hand.joints_by_name(names[1:])
        np.testing.assert_allclose(q[0], np.linspace(0, 1, 16), atol=1e-6)
        assert hand.tactile_layout.width == 3750
        assert sum(p.taxels for p in hand.tactile_layout.pads) == 1140
        assert "left" not in ep.hands and ep.cameras == []
