"""Lazy reading of DF-2 (``*_glove.hdf5``) and DF-2R (``*_dh13.hdf5``) episodes.

:func:`open_episode` probes the layout, reads only the small arrays it needs to describe the episode
(clocks, calibration) and keeps the file open; everything per-frame is read on request, by frame range.
Frames and units: every pose is a 4x4 ``T_world_x`` in the DF-2 world (origin at ``RGBD_0``), metres,
radians. Stored quaternions are ``wxyz``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import h5py
import numpy as np

from .conventions import (
    DEPTH_UNIT_TO_METRES,
    DepthUnit,
    ExtrinsicsConvention,
    ExtrinsicsProbe,
    ProbeCamera,
    extrinsics_to_T_world_cam,
    probe_extrinsics,
)
from .errors import Anomaly, EpisodeError
from .layout import Layout, attr_text, parse_floats, probe_layout
from .source import EpisodeSource, Frames, Read, normalise_frames
from .streams import CameraStream, read_camera_streams
from .tracks import Hand, ObjectTrack, read_hand, read_object_track

if TYPE_CHECKING:
    from ..video.stream import VideoStream

__all__ = ["Episode", "open_episode"]


@dataclass
class Episode:
    """An open DF-2 / DF-2R episode. Use as a context manager or call :meth:`close`."""

    path: Path
    layout: Layout
    timestamps_us: np.ndarray
    hands: dict[str, Hand]
    action_hands: dict[str, Hand]
    objects: list[ObjectTrack]
    cameras: list[CameraStream]
    meta: dict[str, str]
    attrs: dict[str, str]
    instruction: str
    audio_samplerate: float | None
    anomalies: list[Anomaly]
    extrinsics_convention: ExtrinsicsConvention
    extrinsics_probe: ExtrinsicsProbe | None
    depth_unit: DepthUnit
    _src: EpisodeSource = field(repr=False)
    _videos: dict[str, VideoStream] = field(default_factory=dict, repr=False)

    # -- basics ----------------------------------------------------------------------------------------
    @property
    def label(self) -> str:
        return str(self.path)

    @property
    def n_frames(self) -> int:
        return int(self.timestamps_us.shape[0])

    @property
    def duration_s(self) -> float:
        if self.n_frames < 2:
            return 0.0
        return float(self.timestamps_us[-1] - self.timestamps_us[0]) * 1e-6

    @property
    def fps(self) -> float:
        return (self.n_frames - 1) / self.duration_s if self.duration_s > 0 else 0.0

    @property
    def stem(self) -> str:
        """The whole file stem: ``episode_index`` alone is not unique across capture groups."""
        return self.path.name.removesuffix(".hdf5").removesuffix(".h5")

    def close(self) -> None:
        for video in self._videos.values():
            video.close()
        self._videos.clear()
        self._src.close()

    def __enter__(self) -> Episode:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- cameras ---------------------------------------------------------------------------------------
    def camera(self, name: str) -> CameraStream:
        """A stream by name (``RGB_Camera4``, ``RGBD_0/color``; ``RGBD_0`` means its colour stream)."""
        for cam in self.cameras:
            if cam.name == name or (cam.stream == "color" and cam.group == name):
                return cam
        raise KeyError(f"{self.label}: no camera {name!r}; cameras are {', '.join(c.name for c in self.cameras)}")

    def video(self, name: str, *, proxy: bool = False) -> VideoStream:
        """The decoded stream of camera ``name``, opened once per episode.

        ``proxy=True`` also builds (once, in the background, into the user cache) an all-intra MJPEG copy that
        serves random access quickly: long-GOP streams otherwise decode up to a whole GOP per random frame.
        """
        from ..video.stream import VideoStream

        cam = self.camera(name)
        if cam.name in self._videos and proxy and not self._videos[cam.name].proxy_requested:
            self._videos.pop(cam.name).close()
        if cam.name not in self._videos:
            ds = cam.payload()
            self._videos[cam.name] = VideoStream(
                ds, key=f"{self.path.resolve()}:{cam.paths.data}", label=f"{self.label}:{cam.paths.data}", proxy=proxy
            )
        return self._videos[cam.name]

    def aligned_depth(self, camera: str, frames: Frames | None = None) -> np.ndarray:
        """(n, H, W) float32 depth in metres (``depth_unit`` setting) of an RGB-D camera, per observation frame."""
        cam = self.camera(camera)
        paths = next((c for c in self.layout.cameras if c.name == cam.group), None)
        if paths is None or paths.aligned_depth is None:
            raise EpisodeError(self.label, f"{cam.group}/aligned_depth", "an (n, H, W) uint16 depth dataset")
        sel = normalise_frames(frames, self.n_frames)
        raw = self._src.read(paths.aligned_depth, sel, expected="(n, H, W) uint16 depth")
        return raw.astype(np.float32) * np.float32(DEPTH_UNIT_TO_METRES[self.depth_unit])

    def audio(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """(k,) float64 PCM samples (see ``audio_samplerate``)."""
        if self.layout.audio is None:
            raise EpisodeError(self.label, self.layout.observation + "/audio", "a (samples, 1) PCM dataset")
        data = self._src.read(self.layout.audio, slice(start, stop), expected="(samples, 1) PCM")
        return np.asarray(data, dtype=np.float64).reshape(-1)

    @contextlib.contextmanager
    def record_reads(self) -> Iterator[list[Read]]:
        """Every dataset read of this episode within the block, as ``(HDF5 path, frame selection)`` appended to
        the list yielded (what an accessor reads, e.g. that a frame's geometry reads one row of each dataset)."""
        with self._src.record_reads() as reads:
            yield reads

    def set_extrinsics_convention(self, convention: ExtrinsicsConvention) -> None:
        extrinsics_to_T_world_cam(np.eye(4), convention)  # validates the name
        self.extrinsics_convention = convention


# --------------------------------------------------------------------------------------------------------
# opening
# --------------------------------------------------------------------------------------------------------


def open_episode(
    path: str | Path,
    *,
    extrinsics: ExtrinsicsConvention | Literal["auto"] = "auto",
    depth_unit: DepthUnit = "mm",
) -> Episode:
    """Open a DF-2 / DF-2R episode lazily.

    ``extrinsics``: how stored camera 4x4s are read; ``"auto"`` runs :func:`probe_extrinsics` on the
    wrists and objects. Raises :class:`EpisodeError` for a file that is not an episode at all; partly bad
    files open with the problems listed in ``Episode.anomalies``.
    """
    path = Path(path)
    label = str(path)
    if not path.exists():
        raise EpisodeError(label, "/", "an existing DF-2 HDF5 file", found="no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise EpisodeError(label, "/", "a readable HDF5 file", found=f"{exc}") from exc
    try:
        return _build_episode(f, path, extrinsics=extrinsics, depth_unit=depth_unit)
    except Exception:
        f.close()
        raise


def _build_episode(
    f: h5py.File, path: Path, *, extrinsics: ExtrinsicsConvention | Literal["auto"], depth_unit: DepthUnit
) -> Episode:
    label = str(path)
    src = EpisodeSource(f, label)
    layout = probe_layout(f, file_label=label)
    anomalies = layout.anomalies
    ts = src.read(layout.aligned_timestamp, expected="(n,) int64 microseconds")
    if ts.ndim != 1 or ts.size == 0 or ts.dtype.kind not in "iu":
        raise EpisodeError(
            label,
            layout.aligned_timestamp,
            "a non-empty (n,) int64 dataset of microseconds",
            found=f"shape {ts.shape} dtype {ts.dtype}",
        )
    ts = ts.astype(np.int64)
    n = int(ts.size)
    if np.any(np.diff(ts) <= 0):
        anomalies.append(Anomaly("clock", layout.aligned_timestamp, "reference clock is not strictly increasing"))
    if depth_unit not in DEPTH_UNIT_TO_METRES:
        raise ValueError(f"unknown depth unit {depth_unit!r}; expected one of {sorted(DEPTH_UNIT_TO_METRES)}")

    hands = {side: read_hand(src, side, p, n, anomalies) for side, p in layout.hands.items()}
    action_hands = {side: read_hand(src, side, p, n, anomalies) for side, p in layout.action_hands.items()}
    read_tracks = [read_object_track(src, p, n, anomalies) for p in layout.objects]
    objects = [o for o in read_tracks if o is not None]
    meta = _read_meta(f, layout)
    root = f[layout.root]
    attrs = {k: attr_text(v) for k, v in root.attrs.items()}
    instruction, samplerate = "", None
    if layout.audio is not None:
        audio = f[layout.audio]
        instruction = attr_text(audio.attrs.get("txt", ""))
        if "samplerate" in audio.attrs:
            samplerate = float(parse_floats(audio.attrs["samplerate"])[0])
    episode = Episode(
        path=path,
        layout=layout,
        timestamps_us=ts,
        hands=hands,
        action_hands=action_hands,
        objects=objects,
        cameras=[],
        meta=meta,
        attrs=attrs,
        instruction=instruction,
        audio_samplerate=samplerate,
        anomalies=anomalies,
        extrinsics_convention="T_world_cam",
        extrinsics_probe=None,
        depth_unit=depth_unit,
        _src=src,
    )
    for cam_paths in layout.cameras:
        episode.cameras.extend(read_camera_streams(src, cam_paths, episode, anomalies))
    if extrinsics == "auto":
        episode.extrinsics_probe = _run_probe(episode)
        episode.extrinsics_convention = episode.extrinsics_probe.chosen
    else:
        episode.set_extrinsics_convention(extrinsics)
    return episode


def _read_meta(f: h5py.File, layout: Layout) -> dict[str, str]:
    if layout.meta is None:
        return {}
    meta = f[layout.meta]
    out = {k: attr_text(v) for k, v in meta.attrs.items()}
    if isinstance(meta, h5py.Group):
        for key, item in meta.items():
            if isinstance(item, h5py.Dataset) and item.size <= 64:
                out[key] = attr_text(item[()])
    return out


def _run_probe(episode: Episode, max_frames: int = 60) -> ExtrinsicsProbe:
    """Wrists and valid object positions at up to ``max_frames`` evenly spaced frames, into every camera."""
    frames = np.unique(np.linspace(0, episode.n_frames - 1, min(max_frames, episode.n_frames)).astype(int))
    points = []
    for hand in episode.hands.values():
        if hand.paths.handpose is not None:
            points.append(hand.handpose(frames)[:, :3])
    for obj in episode.objects:
        T = obj.T_world_obj(frames)
        points.append(T[obj.valid(frames), :3, 3])
    pts = np.concatenate(points) if points else np.zeros((0, 3))
    cams = [
        ProbeCamera(c.name, c.extrinsics, c.K, c.dist, c.width, c.height)
        for c in episode.cameras
        if c.extrinsics is not None
    ]
    return probe_extrinsics(cams, pts)
