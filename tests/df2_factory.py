"""Small hand-made DF-2 files for reader tests, written through the project's own writer, and ways to break them.

The tiny episode: 20 observation frames at 30 Hz; a right and a left hand in front of two cameras; one object;
RGB_Camera3 (HEVC Annex-B, 64x48, its own 40 Hz clock starting earlier) and RGBD_0 (Matroska colour/left/right).
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from robopaint_studio.episode.tactile import HEADER_WIDTH
from robopaint_studio.episode.writer import (
    label_attr,
    write_extrinsics,
    write_hand,
    write_inner_extrinsic,
    write_intrinsics,
    write_object,
    write_payload,
)
from robopaint_studio.geometry import invert_transform, look_at, matrix_to_pose7_wxyz
from robopaint_studio.sample.generate import STORED_JOINT_ORDER, STORED_PAD_ORDER
from robopaint_studio.video.encode import encode_frames

N = 20
PAD_TAXELS = {"palm_sensor1": 63, "J32L": 63, "J42L": 84, "M6L": 116, "S22L": 55, "S32L": 25, "S6L": 96,
              "Z22L": 55, "Z32L": 25, "Z6L": 96, "W22L": 55, "W32L": 25, "W6L": 96, "X22L": 55, "X6L": 96}
PAD_WIDTHS = [HEADER_WIDTH + 3 * PAD_TAXELS[p] for p in STORED_PAD_ORDER]
W, H = 64, 48
K_SMALL = np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]])


def frames_video(count: int, seed: int) -> list[np.ndarray]:
    """Distinct frames: a gradient that moves with the frame number."""
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 255, size=(H, W, 3), dtype=np.uint8)
    out = []
    for k in range(count):
        frame = base.copy()
        frame[:, :, 0] = (np.arange(W)[None, :] * 4 + k * 9) % 256
        out.append(frame)
    return out


def wrist_positions() -> np.ndarray:
    """(N, 3) right-wrist positions in the world (= RGBD_0 frame): ~0.8 m in front of it."""
    t = np.linspace(0, 1, N)
    return np.stack([0.05 * np.sin(3 * t), 0.02 * t, 0.8 + 0.05 * t], axis=1)


def rgb_camera_pose() -> np.ndarray:
    """T_world_cam of RGB_Camera3: off to the side, looking at the workspace."""
    return look_at(eye=[1.2, -0.3, 0.2], target=[0.0, 0.0, 0.8], up=[0, -1, 0])


def write_tiny_episode(path: Path, *, extrinsics_convention: str = "T_world_cam", flat_root: bool = False,
                       rgbd_name: str = "RGBD_0", inner_name: str = "inner_extrinsic") -> Path:
    rng = np.random.default_rng(0)
    obs_us = (1_700_000_000_000_000 + np.arange(N) * 33_333).astype(np.int64)
    with h5py.File(path, "w") as f:
        root = f if flat_root else f.create_group("dataset")
        root.attrs["generated_time"] = "2026-01-01 00:00:00"
        root.attrs["data_id"] = "tiny"
        meta = root.create_group("meta")
        meta.attrs["vendor"] = "paxini"
        meta.attrs["task_name"] = label_attr("倒水")
        obs = root.create_group("observation")
        obs.create_dataset("aligned_timestamp", data=obs_us)
        audio = obs.create_dataset("audio", data=rng.standard_normal((1600, 1)) * 0.01)
        audio.attrs["samplerate"] = 16000
        audio.attrs["txt"] = "把水倒进杯子里"
        action = root.create_group("action")
        for side, offset in (("right", 0.0), ("left", -0.15)):
            pos = wrist_positions() + [offset, 0, 0]
            T = np.tile(np.eye(4), (N, 1, 1))
            T[:, :3, 3] = pos
            poses = matrix_to_pose7_wxyz(T)
            joints = rng.uniform(0, 0.5, size=(N, 29))
            tactile = rng.uniform(0, 1, size=(N, sum(PAD_WIDTHS))).astype(np.float32)
            kw = dict(joint_names=STORED_JOINT_ORDER, description=f"exoskeleton_hand_{side}_2_0_description")
            write_hand(obs.create_group(f"{side}hand"), joints=joints, handpose=poses, tactile=tactile,
                       sensor_names=STORED_PAD_ORDER, sensor_lengths=PAD_WIDTHS, **kw)
            nxt = np.r_[np.arange(1, N), N - 1]
            write_hand(action.create_group(f"{side}hand"), joints=joints[nxt], handpose=poses[nxt], **kw)
        T_obj = np.tile(np.eye(4), (N, 1, 1))
        T_obj[:, :3, 3] = wrist_positions() + [0.05, 0.05, 0.0]
        valid = np.ones(N, bool)
        valid[5:8] = False
        write_object(obs, index=0, name="bottle", object_id="7", T_world_obj=T_obj, valid=valid)

        def stored(T_world_cam: np.ndarray) -> np.ndarray:
            return T_world_cam if extrinsics_convention == "T_world_cam" else invert_transform(T_world_cam)

        image = obs.create_group("image")
        image.attrs["checked_cam_name"] = "Camera3"
        cam = image.create_group("RGB_Camera3")
        rgb_us = (obs_us[0] - 200_000 + np.arange(40) * 25_000).astype(np.int64)
        write_payload(cam, "data", encode_frames(frames_video(40, 1), codec="hevc", container="annexb",
                                                 width=W, height=H, fps=40, gop=16))
        cam.create_dataset("timestamp", data=rgb_us)
        write_intrinsics(cam, K=K_SMALL, width=W, height=H, dist=np.zeros(8))
        write_extrinsics(cam, extrinsics=stored(rgb_camera_pose()), relative_to="RGBD_0", calib_date="2026-01-01")
        rgbd = image.create_group(rgbd_name)
        for k, stream in enumerate(("color", "left", "right")):
            sg = rgbd.create_group(stream)
            write_payload(sg, "data", encode_frames(frames_video(N, 10 + k), codec="h264", container="matroska",
                                                    width=W, height=H, fps=30, gop=10))
            write_intrinsics(sg, K=K_SMALL, width=W, height=H, dist=np.zeros(5))
            clock = "timestamp" if stream == "color" else f"{stream}_timestamp"
            rgbd.create_dataset(clock, data=obs_us + 1000 * (k + 1))
        write_extrinsics(rgbd["color"], extrinsics=np.eye(4), relative_to=rgbd_name, calib_date="2026-01-01")
        T_color_left = np.eye(4)
        T_color_left[0, 3] = -0.03
        write_inner_extrinsic(rgbd, {"left_to_color": T_color_left}, name=inner_name)
        rgbd.create_dataset("aligned_depth", data=np.full((N, H, W), 800, np.uint16))
    return path
