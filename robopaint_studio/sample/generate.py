"""Generate a synthetic DF-2 episode that follows the real layout to the letter.

Content comes from :mod:`.script` (a right glove grasps a bottle and pours; the left hand rests), images
from :mod:`.render` (MuJoCo, each camera's own calibration and distortion), tactile from :mod:`.tactile`.
This module samples it on the file's clocks and writes the tree with :mod:`robopaint_studio.episode.writer`:

- observation clock ``aligned_timestamp`` at 30 Hz (µs, small jitter) shared by hands and objects;
- RGB cameras on their own faster clock (40 Hz) that starts earlier and ends later, HEVC Annex-B payloads;
- RGB-D cameras in Matroska/H.264 with colour/left/right streams and one clock per eye, ``inner_extrinsic``
  JSON, and ``aligned_depth`` (uint16 millimetres, per observation frame) on ``RGBD_0``;
- ``action`` = observation shifted by one frame.

What a real file cannot carry (the extrinsics direction used, the true object pose while tracking is
flagged invalid) goes to ``/robopaint_ground_truth``, which readers of real files ignore.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import h5py
import numpy as np

from ..episode.conventions import ExtrinsicsConvention
from ..episode.tactile import HEADER_WIDTH, TactileLayout, encode_pads
from ..episode.writer import (
    atomic_h5,
    label_attr,
    write_extrinsics,
    write_hand,
    write_inner_extrinsic,
    write_intrinsics,
    write_object,
    write_payload,
)
from ..geometry import invert_transform, matrix_to_pose7_wxyz

#: Tactile pads of the glove in the order real files store them.
__all__ = ["AUDIO_RATE", "GROUND_TRUTH_GROUP", "INSTRUCTION", "OBS_FPS", "RGB_FPS", "SampleOptions", "generate_sample"]

STORED_PAD_ORDER = (
    "palm_sensor1", "J32L", "J42L", "M6L", "S22L", "S32L", "S6L", "Z22L", "Z32L", "Z6L",
    "W22L", "W32L", "W6L", "X22L", "X6L",
)  # fmt: skip
#: Glove joints in the order real files store them (the URDF lists them differently: index by name).
STORED_JOINT_ORDER = tuple(
    f"{finger}{i}J" for finger in ("J",) for i in range(1, 5)
) + tuple(f"{finger}{i}J" for finger in ("M", "X", "S", "Z", "W") for i in range(1, 6))

OBS_FPS = 30.0
RGB_FPS = 40.0
RGB_LEAD_S = 0.35  # the RGB clock starts this much before the first observation
RGB_TAIL_S = 0.2
RGBD_LEAD_FRAMES = 3
EPOCH_US = 1_765_600_000_000_000  # a plausible wall-clock start (µs since 1970)
AUDIO_RATE = 16_000
INSTRUCTION = "拿起瓶子，把水倒进杯子里，然后把瓶子放回桌上"
GROUND_TRUTH_GROUP = "robopaint_ground_truth"


@dataclass(frozen=True)
class SampleOptions:
    """What to generate. ``full`` approaches real size (11 RGB at 1920x1200, 3 RGB-D at 1280x720, 30 s)."""

    seed: int = 0
    full: bool = False
    duration_s: float | None = None
    extrinsics_convention: ExtrinsicsConvention = "T_world_cam"
    gop: int = 250
    crf: int = 23
    workers: int = 1

    @property
    def duration(self) -> float:
        return self.duration_s if self.duration_s is not None else (30.0 if self.full else 5.0)


@dataclass(frozen=True)
class _StreamJob:
    options: SampleOptions
    camera: str  # CameraSpec.name plus "/<kind>" for RGB-D streams
    times_s: np.ndarray
    codec: Literal["hevc", "h264"]
    container: Literal["annexb", "matroska", "mp4"]
    out_path: str
    depth_path: str | None = None  # also render depth at these times, to this .npy (uint16 mm)


def _scene(options: SampleOptions):
    from .rig import make_rig
    from .script import SampleScript

    rig = make_rig(seed=options.seed, full=options.full)
    script = SampleScript(seed=options.seed, duration_s=options.duration, rig=rig)
    return rig, script


def _camera_by_key(rig, key: str):
    for cam in rig.all_cameras():
        if _stream_key(cam) == key:
            return cam
    raise KeyError(key)


def _stream_key(cam) -> str:
    """The reader's stream name: ``RGB_Camera{i}`` or ``RGBD_{i}/{color,left,right}``."""
    if cam.kind == "rgb":
        return cam.name
    stream = cam.kind.removeprefix("rgbd_")
    return f"{cam.name.removesuffix('_' + stream)}/{stream}"


def _render_stream(job: _StreamJob) -> tuple[str, int]:
    """Worker: render one camera at its own clock and encode it to ``job.out_path``."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from ..video.encode import VideoEncoder
    from .render import make_renderer

    rig, script = _scene(job.options)
    renderer = make_renderer(rig, script)
    cam = _camera_by_key(rig, job.camera)
    fps = RGB_FPS if cam.kind == "rgb" else OBS_FPS
    depths = []
    with VideoEncoder(job.out_path, codec=job.codec, container=job.container, width=cam.width, height=cam.height,
                      fps=fps, gop=job.options.gop, crf=job.options.crf) as encoder:
        for t in job.times_s:
            rgb, depth = renderer.render(cam, script.state_at(float(t)), depth=job.depth_path is not None)
            encoder.add(rgb)
            if depth is not None:
                depths.append(np.clip(np.nan_to_num(depth * 1000.0, nan=0.0, posinf=0.0), 0, 65535).astype(np.uint16))
    if job.depth_path is not None:
        np.save(job.depth_path, np.stack(depths))
    return job.out_path, len(job.times_s)


def _make_clocks(rng: np.random.Generator, duration: float) -> dict[str, np.ndarray]:
    """Timestamps in µs: the observation clock and one per stream (keys as :func:`_stream_key`)."""
    n = int(round(duration * OBS_FPS))
    period = 1e6 / OBS_FPS
    jitter = rng.uniform(-400, 400, size=n)
    obs = (EPOCH_US + np.round(np.arange(n) * period + jitter)).astype(np.int64)
    return {"observation": obs}


def _stream_times_us(rng: np.random.Generator, obs_us: np.ndarray, cam) -> np.ndarray:
    if cam.kind == "rgb":
        skew = rng.uniform(0, 2000)
        start = obs_us[0] - RGB_LEAD_S * 1e6 + skew
        stop = obs_us[-1] + RGB_TAIL_S * 1e6
        m = int((stop - start) * RGB_FPS / 1e6) + 1
        return np.round(start + np.arange(m) * 1e6 / RGB_FPS).astype(np.int64)
    # RGB-D streams run on the reference clock with a per-eye offset and a few frames of lead.
    offset = {"rgbd_color": 1200.0, "rgbd_left": -800.0, "rgbd_right": 500.0}[cam.kind] + rng.uniform(-200, 200)
    period = 1e6 / OBS_FPS
    lead = obs_us[0] - period * np.arange(RGBD_LEAD_FRAMES, 0, -1)
    return np.round(np.concatenate([lead, obs_us]) + offset).astype(np.int64)


def _tactile_rows(script, states, layout: TactileLayout) -> dict[str, np.ndarray]:
    """Per side, (n, width) tactile rows in ``layout`` (stored pad order) from the script's contact model."""
    n = len(states)
    pads: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {"right": {}, "left": {}}
    for i, state in enumerate(states):
        for side, (forces, headers) in script.tactile(state, noise_key=i).items():
            for name in layout.names:
                if name not in pads[side]:
                    pads[side][name] = (np.zeros((n, HEADER_WIDTH), np.float32),
                                        np.zeros((n, *forces[name].shape), np.float32))
                pads[side][name][0][i] = headers[name]
                pads[side][name][1][i] = forces[name]
    return {side: encode_pads(layout, per_pad, n) for side, per_pad in pads.items()}


def _audio(rng: np.random.Generator, duration: float) -> np.ndarray:
    """(samples, 1) float64 PCM: a spoken-instruction-like burst, room noise and a clink while pouring."""
    t = np.arange(int((duration + RGB_LEAD_S) * AUDIO_RATE)) / AUDIO_RATE
    voice = np.zeros_like(t)
    speaking = t < min(1.5, duration / 3)
    f0 = 140 + 20 * np.sin(2 * np.pi * 3 * t)
    voice[speaking] = 0.2 * np.sin(2 * np.pi * np.cumsum(f0) / AUDIO_RATE)[speaking] * (
        0.5 + 0.5 * np.sin(2 * np.pi * 4 * t[speaking])
    )
    noise = 0.005 * rng.standard_normal(t.size)
    return (voice + noise).reshape(-1, 1)


def generate_sample(
    out: str | Path, options: SampleOptions = SampleOptions(), *, progress: Callable[[str], None] | None = None
) -> Path:
    """Write a DF-2 sample episode to ``out`` (atomically). Deterministic per ``options``."""
    from ..models.frames import T_WRIST_BASE
    from ..models.glove import GloveModel

    say = progress or (lambda _msg: None)
    t_start = time.perf_counter()
    out = Path(out)
    rng = np.random.default_rng(options.seed + 1000)
    rig, script = _scene(options)
    clocks = _make_clocks(rng, options.duration)
    obs_us = clocks["observation"]

    def to_s(us: np.ndarray) -> np.ndarray:
        return (np.asarray(us, dtype=np.float64) - obs_us[0]) * 1e-6

    states = [script.state_at(float(t)) for t in to_s(obs_us)]

    gloves = {side: GloveModel.load(side=side) for side in ("right", "left")}
    counts = gloves["right"].taxel_counts()
    layout = TactileLayout.from_attributes(
        STORED_PAD_ORDER, [HEADER_WIDTH + 3 * counts[p] for p in STORED_PAD_ORDER],
        sum(HEADER_WIDTH + 3 * counts[p] for p in STORED_PAD_ORDER),
    )

    with tempfile.TemporaryDirectory(prefix="robopaint_sample_") as tmp:
        jobs: list[_StreamJob] = []
        stream_times: dict[str, np.ndarray] = {}
        for cam in rig.all_cameras():
            key = _stream_key(cam)
            times_us = _stream_times_us(rng, obs_us, cam)
            stream_times[key] = times_us
            rgb = cam.kind == "rgb"
            jobs.append(_StreamJob(
                options=options, camera=key, times_s=to_s(times_us),
                codec="hevc" if rgb else "h264", container="annexb" if rgb else "matroska",
                out_path=str(Path(tmp) / (key.replace("/", "_") + (".h265" if rgb else ".mkv"))),
            ))
        depth_cam = rig.rgbd[0].color
        depth_path = str(Path(tmp) / "aligned_depth.npy")
        depth_job = _StreamJob(options=options, camera=_stream_key(depth_cam), times_s=to_s(obs_us), codec="h264",
                               container="matroska", out_path=str(Path(tmp) / "depth_probe.mkv"),
                               depth_path=depth_path)
        all_jobs = [*jobs, depth_job]
        say(f"rendering {len(all_jobs)} streams with {options.workers} worker(s)")
        if options.workers > 1:
            import multiprocessing as mp

            with ProcessPoolExecutor(options.workers, mp_context=mp.get_context("spawn")) as pool:
                for path, count in pool.map(_render_stream, all_jobs):
                    say(f"  {Path(path).name}: {count} frames")
        else:
            for job in all_jobs:
                path, count = _render_stream(job)
                say(f"  {Path(path).name}: {count} frames")

        say("writing HDF5")
        with atomic_h5(out) as f:
            _write_tree(f, options, rig, script, states, obs_us, stream_times, jobs, depth_path, gloves, layout,
                        T_WRIST_BASE, rng)
    say(f"done in {time.perf_counter() - t_start:.1f} s: {out} ({out.stat().st_size / 1e6:.1f} MB)")
    return out


def _stack_hand(states, side: str, glove) -> tuple[np.ndarray, np.ndarray]:
    joints = np.stack([getattr(s, f"joints_{side}") for s in states])  # model joint order
    index = [glove.joint_names.index(name) for name in STORED_JOINT_ORDER]
    T = np.stack([getattr(s, f"T_world_wrist_{side}") for s in states])
    return joints[:, index], matrix_to_pose7_wxyz(T)


def _write_tree(f: h5py.File, options: SampleOptions, rig, script, states, obs_us, stream_times, jobs,
                depth_path: str, gloves, layout: TactileLayout, T_wrist_base: np.ndarray,
                rng: np.random.Generator) -> None:
    n = obs_us.size
    root = f.create_group("dataset")
    root.attrs["generated_time"] = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(obs_us[0] * 1e-6))
    root.attrs["data_id"] = f"robopaint-sample-{options.seed:06d}{'-full' if options.full else ''}"
    meta = root.create_group("meta")
    meta.attrs["vendor"] = "paxini"
    for key, value in {"task_name": "倒水", "scene": "桌面", "objects": "瓶子, 杯子", "operator": "S01",
                       "hand": "右手", "room": "R3"}.items():
        meta.attrs[key] = label_attr(value)

    obs = root.create_group("observation")
    obs.create_dataset("aligned_timestamp", data=obs_us)
    audio = obs.create_dataset("audio", data=_audio(rng, options.duration))
    audio.attrs["samplerate"] = AUDIO_RATE
    audio.attrs["txt"] = INSTRUCTION

    action = root.create_group("action")
    tactile_rows = _tactile_rows(script, states, layout)
    for side in ("right", "left"):
        glove = gloves[side]
        joints, poses = _stack_hand(states, side, glove)
        tactile = tactile_rows[side]
        description = f"exoskeleton_hand_{side}_2_0_description"
        write_hand(obs.create_group(f"{side}hand"), joints=joints, joint_names=STORED_JOINT_ORDER, handpose=poses,
                   description=description, tactile=tactile, sensor_names=layout.names,
                   sensor_lengths=[p.width for p in layout.pads])
        nxt = np.r_[np.arange(1, n), n - 1]
        write_hand(action.create_group(f"{side}hand"), joints=joints[nxt], joint_names=STORED_JOINT_ORDER,
                   handpose=poses[nxt], description=description)

    for k, spec in enumerate(script.objects):
        T = np.stack([s.T_world_obj[spec.name] for s in states])
        valid = np.array([s.obj_valid[spec.name] for s in states])
        write_object(obs, index=k, name=spec.name, object_id=str(spec.obj_id), T_world_obj=T, valid=valid)

    image = obs.create_group("image")
    image.attrs["checked_cam_name"] = f"Camera{rig.rgb[0].name.removeprefix('RGB_Camera')}"
    calib_date = time.strftime("%Y-%m-%d", time.gmtime(obs_us[0] * 1e-6 - 86400 * 3))
    job_by_key = {j.camera: j for j in jobs}

    def stored(T_world_cam: np.ndarray) -> np.ndarray:
        return T_world_cam if options.extrinsics_convention == "T_world_cam" else invert_transform(T_world_cam)

    for cam in rig.rgb:
        g = image.create_group(cam.name)
        with open(job_by_key[cam.name].out_path, "rb") as payload:
            write_payload(g, "data", payload)
        g.create_dataset("timestamp", data=stream_times[cam.name])
        write_intrinsics(g, K=cam.K, width=cam.width, height=cam.height, dist=cam.dist)
        write_extrinsics(g, extrinsics=stored(cam.T_world_cam), relative_to=rig.rgbd[0].name, calib_date=calib_date)
    for rgbd in rig.rgbd:
        g = image.create_group(rgbd.name)
        for stream_name, cam in (("color", rgbd.color), ("left", rgbd.left), ("right", rgbd.right)):
            key = _stream_key(cam)
            sg = g.create_group(stream_name)
            with open(job_by_key[key].out_path, "rb") as payload:
                write_payload(sg, "data", payload)
            write_intrinsics(sg, K=cam.K, width=cam.width, height=cam.height, dist=cam.dist)
            clock = "timestamp" if stream_name == "color" else f"{stream_name}_timestamp"
            g.create_dataset(clock, data=stream_times[key])
        write_extrinsics(g["color"], extrinsics=stored(rgbd.color.T_world_cam), relative_to=rig.rgbd[0].name,
                         calib_date=calib_date)
        write_inner_extrinsic(g, {"left_to_color": rgbd.T_color_left, "right_to_color": rgbd.T_color_right})
        if rgbd is rig.rgbd[0]:
            depth = np.load(depth_path, mmap_mode="r")
            h, w = depth.shape[1:]
            ds = g.create_dataset("aligned_depth", shape=depth.shape, dtype=np.uint16, chunks=(1, h, w),
                                  compression="gzip", compression_opts=1)
            for i in range(depth.shape[0]):
                ds[i] = depth[i]

    gt = f.create_group(GROUND_TRUTH_GROUP)
    gt.attrs["description"] = "Ground truth of the synthetic sample; not part of the DF-2 format."
    gt.attrs["extrinsics_convention"] = options.extrinsics_convention
    gt.attrs["depth_unit"] = "mm"
    gt.attrs["seed"] = options.seed
    gt.attrs["full"] = options.full
    gt.attrs["duration_s"] = options.duration
    gt.create_dataset("T_world_room", data=rig.T_world_room)
    gt.create_dataset("T_wrist_base", data=T_wrist_base)
    cams = gt.create_group("T_world_cam")
    for cam in rig.all_cameras():
        cams.create_dataset(_stream_key(cam), data=cam.T_world_cam)
    for spec in script.objects:
        gt.create_dataset(f"T_world_obj/{spec.name}", data=np.stack([s.T_world_obj[spec.name] for s in states]))
    gt.create_dataset("grasp", data=np.array([s.grasp for s in states]))
    for side in ("right", "left"):
        gt.create_dataset(f"joints_{side}", data=np.stack([getattr(s, f"joints_{side}") for s in states]))
        gt[f"joints_{side}"].attrs["joint_names"] = np.array(gloves[side].joint_names, dtype=h5py.string_dtype())
