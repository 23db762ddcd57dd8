"""The generated sample episode: the real DF-2 layout to the letter, physically consistent content, frame-exact
video, and reprojection through the reader that lands on the rendered pixels."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest

from robopaint_studio.episode import open_episode
from robopaint_studio.geometry import invert_transform, project_points
from robopaint_studio.sample.generate import GROUND_TRUTH_GROUP, SampleOptions, generate_sample

os.environ.setdefault("MUJOCO_GL", "egl")

ANNEXB = (b"\x00\x00\x00\x01", b"\x00\x00\x01")
EBML = b"\x1a\x45\xdf\xa3"


@pytest.fixture(scope="session")
def scene(sample):
    from robopaint_studio.sample.render import make_renderer
    from robopaint_studio.sample.rig import make_rig
    from robopaint_studio.sample.script import SampleScript

    with h5py.File(sample) as f:
        gt = f[GROUND_TRUTH_GROUP].attrs
        seed, full, duration = int(gt["seed"]), bool(gt["full"]), float(gt["duration_s"])
    rig = make_rig(seed=seed, full=full)
    script = SampleScript(seed=seed, duration_s=duration, rig=rig)
    return rig, script, make_renderer(rig, script)


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float(10 * np.log10(255.0**2 / max(mse, 1e-12)))


def test_layout_to_the_letter(sample):
    assert sample.stat().st_size < 20e6
    with h5py.File(sample) as f:
        root = f["dataset"]
        assert {"generated_time", "data_id"} <= set(root.attrs)
        assert root["meta"].attrs["vendor"] == "paxini"
        label = root["meta"].attrs["task_name"]
        assert label.shape == (1,) and label[0].decode() if isinstance(label[0], bytes) else label[0] == "倒水"
        obs = root["observation"]
        ts = obs["aligned_timestamp"]
        n = ts.shape[0]
        assert ts.dtype == np.int64 and n == 150
        audio = obs["audio"]
        assert audio.dtype == np.float64 and audio.ndim == 2 and audio.shape[1] == 1
        assert audio.attrs["samplerate"] == 16000 and "瓶子" in audio.attrs["txt"]
        for group in (root["action"], obs):
            for side in ("lefthand", "righthand"):
                joints = group[f"{side}/joints/data"]
                assert joints.shape == (n, 29) and joints.dtype == np.float32
                names = [x.decode() if isinstance(x, bytes) else x for x in joints.attrs["joint_names"]]
                assert names[:10] == ["J1J", "J2J", "J3J", "J4J", "M1J", "M2J", "M3J", "M4J", "M5J", "X1J"]
                pose = group[f"{side}/handpose/data"]
                assert pose.shape == (n, 7) and pose.attrs["order"] == "[x, y, z, qw, qx, qy, qz]"
        hand = obs["righthand"]
        assert hand.attrs["description"] == "exoskeleton_hand_right_2_0_description"
        assert hand["handpose/data"].attrs["source_camera"] == "RGBD_0"
        tac = hand["tactile/data"]
        assert tac.shape == (n, 3465) and tac.dtype == np.float32
        assert len(tac.attrs["sensor_names"]) == 15 and int(np.sum(tac.attrs["sensor_lengths"])) == 3465
        for k in (0, 1):
            obj = obs[f"obj{k}/data"]
            assert obj.shape == (n, 17) and {"obj_name", "obj_id", "order"} <= set(obj.attrs)
        image = obs["image"]
        assert "checked_cam_name" in image.attrs
        rgb = sorted(k for k in image if k.startswith("RGB_"))
        ids = [int(k.removeprefix("RGB_Camera")) for k in rgb]
        assert ids != list(range(len(ids))), "RGB camera ids must not be contiguous"
        for name in rgb:
            cam = image[name]
            assert cam["data"].ndim == 1 and cam["data"].dtype == np.uint8
            assert bytes(cam["data"][:4]) in (ANNEXB[0],) or bytes(cam["data"][:3]) == ANNEXB[1]
            cam_ts = cam["timestamp"][:]
            assert cam_ts.size > n and cam_ts[0] < ts[0] and cam_ts[-1] > ts[-1]
            assert np.median(np.diff(cam_ts)) < np.median(np.diff(ts[:])), "RGB clock must be faster"
            intr = cam["intrinsics"]
            assert intr.shape == (3, 3) and {"width", "height", "distortion"} <= set(intr.attrs)
            assert isinstance(intr.attrs["distortion"], str) and len(intr.attrs["distortion"].split(",")) == 8
            assert cam["extrinsics"].shape == (4, 4)
            assert {"calib_date", "relative_to_who"} <= set(cam["extrinsics"].attrs)
        rgbd = sorted(k for k in image if k.startswith("RGBD_"))
        assert rgbd[0] == "RGBD_0"
        for name in rgbd:
            cam = image[name]
            for stream in ("color", "left", "right"):
                assert bytes(cam[f"{stream}/data"][:4]) == EBML
                assert len(cam[f"{stream}/intrinsics"].attrs["distortion"].split(",")) == 5
            assert {"timestamp", "left_timestamp", "right_timestamp"} <= set(cam)
            assert not np.array_equal(cam["left_timestamp"][:], cam["right_timestamp"][:])
            assert cam["color/extrinsics"].attrs["relative_to_who"] == "RGBD_0"
            inner = json.loads(cam["inner_extrinsic"][()].item().decode("utf-8"))
            assert np.asarray(inner["left_to_color"]).shape == (4, 4)
            assert ("aligned_depth" in cam) == (name == "RGBD_0")
        depth = image["RGBD_0/aligned_depth"]
        assert depth.dtype == np.uint16 and depth.shape[0] == n and len(depth.attrs) == 0
        np.testing.assert_allclose(image["RGBD_0/color/extrinsics"][:], np.eye(4), atol=1e-12)
        assert GROUND_TRUTH_GROUP in f and GROUND_TRUTH_GROUP not in root


def test_content_is_physically_consistent(sample):
    from robopaint_studio.models.glove import GloveModel

    with open_episode(sample) as ep, h5py.File(sample) as f:
        gt = f[GROUND_TRUTH_GROUP]
        grasp = gt["grasp"][:]
        for side in ("right", "left"):
            glove = GloveModel.load(side=side)
            hand = ep.hands[side]
            q = hand.joints_by_name(list(glove.joint_names))
            assert np.all(q >= glove.lower - 1e-5) and np.all(q <= glove.upper + 1e-5)
            # action = observation shifted by one frame
            np.testing.assert_array_equal(ep.action_hands[side].joints()[:-1], hand.joints()[1:])
            np.testing.assert_array_equal(ep.action_hands[side].handpose()[-1], hand.handpose()[-1])
        bottle = next(o for o in ep.objects if o.name == "bottle")
        T_wrist = ep.hands["right"].T_world_wrist()
        held = np.flatnonzero(grasp > 0.999)
        assert held.size > 20
        T_obj = gt["T_world_obj/bottle"][:]
        rel = np.einsum("nij,njk->nik", invert_transform(T_wrist[held]), T_obj[held])
        np.testing.assert_allclose(rel, np.broadcast_to(rel[0], rel.shape), atol=2e-5)
        assert np.ptp(T_obj[held, :3, 3], axis=0).max() > 0.05, "the bottle must move while held"
        valid = bottle.valid()
        assert 0 < (~valid).sum() < 15 and set(np.flatnonzero(~valid)) <= set(held)
        # reader's valid poses are the true ones
        np.testing.assert_allclose(bottle.T_world_obj()[valid], T_obj[valid], atol=1e-5)
        before = np.flatnonzero(grasp == 0)[:10]
        pads = ep.hands["right"].tactile(pads=["M6L", "S6L", "Z6L"])
        for name, pad in pads.items():
            assert pad.total[held].mean() > 5 * max(pad.total[before].mean(), 0.05), name
        left = ep.hands["left"].tactile(pads=["S6L"])["S6L"]
        assert left.total.max() < 0.5 * pads["S6L"].total[held].mean()


def test_extrinsics_probe_on_sample_both_directions(sample, tmp_path):
    with open_episode(sample) as ep, h5py.File(sample) as f:
        assert ep.extrinsics_probe.chosen == "T_world_cam" and ep.extrinsics_probe.decisive
        for cam in ep.cameras:
            np.testing.assert_allclose(cam.camera().T_world_cam, f[f"{GROUND_TRUTH_GROUP}/T_world_cam/{cam.name}"][:],
                                       atol=1e-9)
    flipped = tmp_path / "flipped_glove.hdf5"
    shutil.copy(sample, flipped)
    with h5py.File(flipped, "a") as f:
        def visit(name, item):
            if isinstance(item, h5py.Dataset) and name.endswith("extrinsics"):
                item[...] = invert_transform(item[()])
        f["dataset/observation/image"].visititems(visit)
    with open_episode(flipped) as ep, h5py.File(sample) as f:
        assert ep.extrinsics_probe.chosen == "T_cam_world" and ep.extrinsics_probe.decisive, \
            ep.extrinsics_probe.describe()
        cam = ep.camera("RGB_Camera5")
        np.testing.assert_allclose(cam.camera().T_world_cam, f[f"{GROUND_TRUTH_GROUP}/T_world_cam/RGB_Camera5"][:],
                                   atol=1e-9)


@pytest.mark.parametrize("name", ["RGB_Camera2", "RGBD_1/color", "RGBD_0/left"])
def test_decoded_frames_match_renders(sample, scene, name):
    """Frame-exact random access: decoded frame k is the frame rendered at that stream's timestamp k."""
    rig, script, renderer = scene
    with open_episode(sample) as ep:
        cam = ep.camera(name)
        video = cam.video()
        assert video.num_frames == cam.timestamps_us.size
        spec = rig.camera(name.replace("/color", "").replace("/", "_"))
        t0 = ep.timestamps_us[0]
        rng = np.random.default_rng(1)
        for k in rng.permutation(video.num_frames)[:4]:
            t = (cam.timestamps_us[k] - t0) * 1e-6
            rendered, _ = renderer.render(spec, script.state_at(float(t)))
            assert _psnr(video.frame(int(k)), rendered) > 30, (name, k)


def test_reprojection_through_the_reader_lands_on_rendered_pixels(sample, scene):
    """Bottle and glove surface points read back from the file and projected with the file's calibration hit the
    rendered surfaces: the renderer's depth at the projected pixel equals the projected depth. Points are taken
    where the surface faces the camera (no grazing silhouettes): the bottle's side towards the camera, and the
    centres of the glove's box faces that point at the camera."""
    rig, script, renderer = scene
    from robopaint_studio.models.frames import T_WRIST_BASE
    from robopaint_studio.models.glove import GloveModel

    glove = GloveModel.load(side="right")
    spec = next(s for s in script.objects if s.name == "bottle")
    radius, height = spec.size[0] / 2, spec.size[1]
    checked = {"bottle": 0, "glove": 0}
    with open_episode(sample) as ep:
        t0 = ep.timestamps_us[0]
        bottle = next(o for o in ep.objects if o.name == "bottle")
        hand = ep.hands["right"]
        for i in (20, 75, 110):
            state = script.state_at(float((ep.timestamps_us[i] - t0) * 1e-6))
            T_obj = bottle.T_world_obj(i)[0]
            q = glove.q_from_named(hand.joints(i)[0], hand.joint_names)
            T_base = hand.T_world_wrist(i)[0] @ T_WRIST_BASE
            links = glove.link_poses(q)
            faces = []  # (centre, outward normal) of every box face of the glove, in the world
            for geom in glove.geometry():
                if geom.kind != "box" or geom.link not in links:
                    continue
                T = T_base @ links[geom.link] @ geom.T_link_geom
                for axis in range(3):
                    for sign in (-1.0, 1.0):
                        normal = sign * T[:3, axis]
                        faces.append((T[:3, 3] + normal * geom.size[axis] / 2, normal))
            face_centres = np.array([c for c, _ in faces])
            face_normals = np.array([nrm for _, nrm in faces])
            for cam in ep.cameras:
                T_world_cam = cam.camera().T_world_cam
                eye = T_world_cam[:3, 3]
                axis_point = T_obj[:3, :3] @ [0, 0, 0.35 * height] + T_obj[:3, 3]
                towards = eye - axis_point
                towards -= T_obj[:3, 2] * (towards @ T_obj[:3, 2])
                front = axis_point + radius * towards / np.linalg.norm(towards)
                to_eye = eye - face_centres
                facing = np.einsum("ni,ni->n", face_normals, to_eye / np.linalg.norm(to_eye, axis=1)[:, None])
                candidates = [("bottle", front)] + [("glove", p) for p in face_centres[facing > 0.8]]
                points = np.array([p for _, p in candidates])
                uv, z = project_points(points, T_world_cam=T_world_cam, K=cam.K, dist=cam.dist)
                render_spec = rig.camera(cam.name.replace("/color", "").replace("/", "_"))
                _, depth = renderer.render(render_spec, state, depth=True)
                for (what, _), (u, v), zi in zip(candidates, uv, z, strict=True):
                    x, y = int(round(u)), int(round(v))
                    if not (1 <= x < cam.width - 1 and 1 <= y < cam.height - 1):
                        continue
                    window = depth[y - 1 : y + 2, x - 1 : x + 2]
                    if abs(window - zi).min() < 0.004:
                        checked[what] += 1  # the rendered surface is where the file says it is
                    else:
                        # Allowed only when something nearer hides the point (boxes overlap at the joints);
                        # a surface behind the point would mean it projects off the object.
                        assert window.min() < zi - 0.004, (what, cam.name, i, zi, window)
    assert checked["bottle"] >= 10 and checked["glove"] >= 20, checked


def test_deterministic_per_seed(short_sample, tmp_path):
    """The same options write the same datasets, every one: the session's short sample (its streams rendered in
    worker processes) against one generated here in this process; another seed moves the hand."""
    with h5py.File(short_sample) as f:
        gt = f[GROUND_TRUTH_GROUP].attrs
        seed, duration = int(gt["seed"]), float(gt["duration_s"])
    a = short_sample
    b = generate_sample(tmp_path / "b_glove.hdf5", SampleOptions(seed=seed, duration_s=duration))
    c = generate_sample(tmp_path / "c_glove.hdf5", SampleOptions(seed=seed + 4, duration_s=duration))
    def datasets(path):
        out = {}
        with h5py.File(path) as f:
            f.visititems(lambda n, d: out.__setitem__(n, d[()]) if isinstance(d, h5py.Dataset) else None)
        return out
    da, db, dc = datasets(a), datasets(b), datasets(c)
    assert da.keys() == db.keys()
    for key in da:
        assert np.array_equal(np.asarray(da[key]), np.asarray(db[key])), key
    assert not np.array_equal(da["dataset/observation/righthand/handpose/data"],
                              dc["dataset/observation/righthand/handpose/data"])


def test_default_command_serves_the_bundled_sample(sample, tmp_path):
    """``robopaint-studio`` alone serves the bundled sample (already in the cache here) on loopback; the page
    loads over HTTP and Ctrl+C stops the server."""
    import signal
    import urllib.request

    from robopaint_studio.cli import BUNDLED_SAMPLE_SEED

    cache = tmp_path / "cache"
    (cache / "samples").mkdir(parents=True)
    shutil.copy(sample, cache / "samples" / f"episode_000000_{BUNDLED_SAMPLE_SEED:06d}_R3_S01_glove.hdf5")
    env = {**os.environ, "ROBOPAINT_CACHE": str(cache)}
    proc = subprocess.Popen([sys.executable, "-m", "robopaint_studio.cli"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip
    try:
        url = None
        for line in proc.stdout:  # type: ignore[union-attr]
            if line.startswith("robopaint studio: http://localhost:"):
                url = line.split()[2]
                break
        assert url is not None, proc.stderr.read() if proc.poll() is not None else "no ready line"  # type: ignore[union-attr]
        with urllib.request.urlopen(url, timeout=30) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) in (0, 130)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
