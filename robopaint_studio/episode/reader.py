"""Lazy reading of DF-2 (``*_glove.hdf5``) and DF-2R (``*_dh13.hdf5``) episodes.

:func:`open_episode` probes the layout, reads only the small arrays it needs to describe the episode
(clocks, calibration) and keeps the file open; everything per-frame is read on request, by frame range.
Frames and units: every pose is a 4x4 ``T_world_x`` in the DF-2 world (origin at ``RGBD_0``), metres,
radians. Stored quaternions are ``wxyz``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import h5py
import numpy as np

from ..geometry import pose7_wxyz_to_matrix
from .clock import Alignment, align_nearest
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
from .layout import CameraPaths, HandPaths, Layout, StreamPaths, attr_names, attr_text, parse_floats, probe_layout
from .tactile import PadFrames, TactileLayout, decode_pad

if TYPE_CHECKING:
    from ..video.stream import VideoStream

Frames = slice | np.ndarray | list[int] | int


def _normalise_frames(frames: Frames | None, n: int) -> slice | np.ndarray:
    if frames is None:
        return slice(0, n)
    if isinstance(frames, int):
        if not -n <= frames < n:
            raise IndexError(f"frame {frames} out of range for {n} frames")
        return slice(frames % n, frames % n + 1)
    if isinstance(frames, slice):
        return slice(*frames.indices(n))
    idx = np.asarray(frames, dtype=np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= n):
        raise IndexError(f"frames out of range for {n} frames")
    return idx


class _Source:
    """The open file and its name, shared by every lazy accessor; wraps h5py errors with their path."""

    def __init__(self, file: h5py.File, label: str) -> None:
        self.file = file
        self.label = label

    def dataset(self, path: str) -> h5py.Dataset:
        return self.file[path]

    def read(self, path: str, frames: slice | np.ndarray = slice(None), *, expected: str) -> np.ndarray:
        try:
            ds = self.file[path]
            if isinstance(frames, np.ndarray):
                # h5py fancy indexing needs increasing unique indices.
                uniq, inverse = np.unique(frames, return_inverse=True)
                return ds[uniq][inverse] if uniq.size else ds[0:0]
            return ds[frames]
        except (OSError, KeyError, ValueError, TypeError) as exc:
            raise EpisodeError(self.label, path, expected, found=f"an unreadable dataset ({exc})") from exc


@dataclass
class Hand:
    """One hand's stream (glove in DF-2, robot hand in DF-2R), observation or action."""

    side: Literal["right", "left"]
    paths: HandPaths
    n_frames: int
    _src: _Source = field(repr=False)
    joint_names: list[str] = field(default_factory=list)
    description: str = ""
    tactile_layout: TactileLayout | None = None

    # -- joints -------------------------------------------------------------------------------------
    def joints(self, frames: Frames | None = None) -> np.ndarray:
        """(n, J) float64 joint angles in radians, in stored order (see ``joint_names``)."""
        if self.paths.joints is None:
            raise EpisodeError(self._src.label, self.paths.group + "/joints/data", "an (n, J) joints dataset")
        sel = _normalise_frames(frames, self.n_frames)
        return self._src.read(self.paths.joints, sel, expected="(n, J) float joints").astype(np.float64)

    def joints_by_name(self, names: list[str] | tuple[str, ...], frames: Frames | None = None) -> np.ndarray:
        """(n, len(names)) joint angles in the order of ``names``; :class:`EpisodeError` (naming the file and the
        joints dataset) when a name is not among its ``joint_names``."""
        index = {name: i for i, name in enumerate(self.joint_names) if name}
        missing = [n for n in names if n not in index]
        if missing:
            shown = ", ".join(missing[:6]) + (f" and {len(missing) - 6} more" if len(missing) > 6 else "")
            raise EpisodeError(self._src.label, str(self.paths.joints), f"the {self.side} hand's joints {shown}",
                               f"joint_names {', '.join(sorted(index)[:6])}{'...' if len(index) > 6 else ''}")
        return self.joints(frames)[:, [index[n] for n in names]]

    # -- wrist pose -----------------------------------------------------------------------------------
    def handpose(self, frames: Frames | None = None) -> np.ndarray:
        """(n, 7) float64 ``[x, y, z, qw, qx, qy, qz]`` as stored (metres, ``wxyz``)."""
        if self.paths.handpose is None:
            raise EpisodeError(self._src.label, self.paths.group + "/handpose/data", "an (n, 7) pose dataset")
        sel = _normalise_frames(frames, self.n_frames)
        return self._src.read(self.paths.handpose, sel, expected="(n, 7) float poses").astype(np.float64)

    def T_world_wrist(self, frames: Frames | None = None) -> np.ndarray:
        """(n, 4, 4) wrist poses in the DF-2 world; NaN where the stored pose is not finite."""
        return pose7_wxyz_to_matrix(self.handpose(frames))

    # -- tactile --------------------------------------------------------------------------------------
    def tactile_rows(self, frames: Frames | None = None) -> np.ndarray:
        """(n, width) raw tactile rows."""
        if self.paths.tactile is None:
            raise EpisodeError(self._src.label, self.paths.group + "/tactile/data", "an (n, W) tactile dataset")
        sel = _normalise_frames(frames, self.n_frames)
        return self._src.read(self.paths.tactile, sel, expected="(n, W) float tactile")

    def tactile(self, frames: Frames | None = None, pads: list[str] | None = None) -> dict[str, PadFrames]:
        """Per-pad decoded tactile (see :mod:`.tactile`) for the given frames."""
        if self.tactile_layout is None:
            raise EpisodeError(
                self._src.label, self.paths.group + "/tactile/data", "sensor_names and sensor_lengths attributes"
            )
        rows = self.tactile_rows(frames)
        chosen = self.tactile_layout.pads if pads is None else [self.tactile_layout.pad(p) for p in pads]
        return {p.name: decode_pad(rows, p) for p in chosen}


@dataclass
class ObjectTrack:
    """A tracked object: ``obj{k}/data`` rows = row-major 4x4 ``T_world_obj`` (16 values) + validity flag."""

    name: str
    object_id: str
    path: str
    n_frames: int
    _src: _Source = field(repr=False)

    def _rows(self, frames: Frames | None) -> np.ndarray:
        sel = _normalise_frames(frames, self.n_frames)
        return self._src.read(self.path, sel, expected="(n, 17) float object rows").astype(np.float64)

    def T_world_obj(self, frames: Frames | None = None) -> np.ndarray:
        """(n, 4, 4) object poses (rows of invalid frames are returned as stored: check :meth:`valid`)."""
        return self._rows(frames)[:, :16].reshape(-1, 4, 4)

    def valid(self, frames: Frames | None = None) -> np.ndarray:
        """(n,) bool: the tracker's validity flag, and a finite pose."""
        return self.pose_and_valid(frames)[1]

    def pose_and_valid(self, frames: Frames | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`T_world_obj` (n, 4, 4) and :meth:`valid` (n,) bool of the same frames, from one read."""
        rows = self._rows(frames)
        return rows[:, :16].reshape(-1, 4, 4), (rows[:, 16] > 0.5) & np.isfinite(rows[:, :16]).all(axis=1)


@dataclass
class Camera:
    """One video stream with its calibration and clock.

    ``name`` is ``RGB_Camera{i}`` for an RGB camera and ``RGBD_{i}/{color,left,right}`` for RGB-D streams.
    ``extrinsics`` is the stored 4x4 (direction per the episode's convention); eyes of an RGB-D camera have
    none of their own: their pose is the colour pose times ``T_color_stream`` (from ``inner_extrinsic``).
    """

    name: str
    group: str
    kind: Literal["rgb", "rgbd"]
    stream: str
    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray
    extrinsics: np.ndarray | None
    relative_to: str
    paths: StreamPaths
    _episode: Episode = field(repr=False)
    T_color_stream: np.ndarray = field(default_factory=lambda: np.eye(4))

    def T_world_cam(self, convention: ExtrinsicsConvention | None = None) -> np.ndarray:
        """4x4 camera pose in the DF-2 world under ``convention`` (default: the episode's setting)."""
        convention = convention or self._episode.extrinsics_convention
        if self.extrinsics is not None:
            return extrinsics_to_T_world_cam(self.extrinsics, convention)
        color = self._episode.camera(f"{self.group}/color")
        if color.extrinsics is None:
            raise EpisodeError(self._episode.label, self.paths.extrinsics or self.group, "camera extrinsics (4x4)")
        return color.T_world_cam(convention) @ self.T_color_stream

    @cached_property
    def timestamps_us(self) -> np.ndarray:
        """(m,) int64 this stream's own clock in microseconds."""
        if self.paths.timestamp is None:
            raise EpisodeError(self._episode.label, self.group + "/timestamp", "an (m,) int64 clock")
        return self._episode._src.read(self.paths.timestamp, expected="(m,) int64 microseconds").astype(np.int64)

    def alignment(self) -> Alignment:
        """Nearest frame of this stream to each observation frame, with the residual in µs."""
        return align_nearest(self._episode.timestamps_us, self.timestamps_us)

    @property
    def has_video(self) -> bool:
        return self.paths.data is not None

    def video(self, *, proxy: bool = False) -> VideoStream:
        """The decoded stream (opened once, cached on the episode); see :meth:`Episode.video`."""
        return self._episode.video(self.name, proxy=proxy)


@dataclass
class Episode:
    """An open DF-2 / DF-2R episode. Use as a context manager or call :meth:`close`."""

    path: Path
    layout: Layout
    timestamps_us: np.ndarray
    hands: dict[str, Hand]
    action_hands: dict[str, Hand]
    objects: list[ObjectTrack]
    cameras: list[Camera]
    meta: dict[str, str]
    attrs: dict[str, str]
    instruction: str
    audio_samplerate: float | None
    anomalies: list[Anomaly]
    extrinsics_convention: ExtrinsicsConvention
    extrinsics_probe: ExtrinsicsProbe | None
    depth_unit: DepthUnit
    _src: _Source = field(repr=False)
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
        self._src.file.close()

    def __enter__(self) -> Episode:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- cameras ---------------------------------------------------------------------------------------
    def camera(self, name: str) -> Camera:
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
            if cam.paths.data is None:
                raise EpisodeError(self.label, cam.group + "/data", "a 1-D uint8 video payload")
            ds = self._src.dataset(cam.paths.data)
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
        sel = _normalise_frames(frames, self.n_frames)
        raw = self._src.read(paths.aligned_depth, sel, expected="(n, H, W) uint16 depth")
        return raw.astype(np.float32) * np.float32(DEPTH_UNIT_TO_METRES[self.depth_unit])

    def audio(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """(k,) float64 PCM samples (see ``audio_samplerate``)."""
        if self.layout.audio is None:
            raise EpisodeError(self.label, self.layout.observation + "/audio", "a (samples, 1) PCM dataset")
        data = self._src.read(self.layout.audio, slice(start, stop), expected="(samples, 1) PCM")
        return np.asarray(data, dtype=np.float64).reshape(-1)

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
    src = _Source(f, label)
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

    hands = {side: _make_hand(src, side, p, n, anomalies) for side, p in layout.hands.items()}
    action_hands = {side: _make_hand(src, side, p, n, anomalies) for side, p in layout.action_hands.items()}
    objects = [_make_object(src, p, n, anomalies) for p in layout.objects]
    objects = [o for o in objects if o is not None]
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
        episode.cameras.extend(_make_cameras(src, cam_paths, episode, anomalies))
    if extrinsics == "auto":
        episode.extrinsics_probe = _run_probe(episode)
        episode.extrinsics_convention = episode.extrinsics_probe.chosen
    else:
        episode.set_extrinsics_convention(extrinsics)
    return episode


def _check_rows(
    src: _Source, path: str | None, n: int, width: int | None, what: str, anomalies: list[Anomaly]
) -> str | None:
    """Keep ``path`` only if it is a 2-D dataset with ``n`` rows (and ``width`` columns when given)."""
    if path is None:
        return None
    ds = src.dataset(path)
    shape = ds.shape
    expected = f"({n}, {width if width is not None else 'W'}) {what}"
    if len(shape) != 2 or (width is not None and shape[1] != width):
        anomalies.append(Anomaly("shape", path, f"expected {expected}, found shape {shape}; ignored"))
        return None
    if shape[0] != n:
        anomalies.append(Anomaly("shape", path, f"expected {expected}, found {shape[0]} rows; ignored"))
        return None
    return path


def _make_hand(src: _Source, side: str, paths: HandPaths, n: int, anomalies: list[Anomaly]) -> Hand:
    f = src.file
    joints = _check_rows(src, paths.joints, n, None, "joint angles", anomalies)
    names: list[str] = []
    if joints is not None:
        width = f[joints].shape[1]
        names = attr_names(f[joints].attrs.get("joint_names"))
        if len(names) != width:
            anomalies.append(
                Anomaly(
                    "names",
                    joints,
                    f"joint_names has {len(names)} names for {width} columns; using joint_0..joint_{width - 1}",
                )
            )
            names = [f"joint_{i}" for i in range(width)]
    handpose = _check_rows(src, paths.handpose, n, 7, "[x, y, z, qw, qx, qy, qz] poses", anomalies)
    if handpose is not None:
        order = attr_text(f[handpose].attrs.get("order", "")).replace(" ", "")
        if order and order != "[x,y,z,qw,qx,qy,qz]":
            anomalies.append(
                Anomaly("order", handpose, f"pose order attribute is {order!r}; read as x,y,z,qw,qx,qy,qz")
            )
    tactile = _check_rows(src, paths.tactile, n, None, "tactile", anomalies)
    layout = None
    if tactile is not None:
        ds = f[tactile]
        try:
            layout = TactileLayout.from_attributes(
                attr_names(ds.attrs.get("sensor_names")),
                [int(x) for x in parse_floats(ds.attrs.get("sensor_lengths", ""))],
                ds.shape[1],
            )
            odd = [p.name for p in layout.pads if not p.decoded]
            if odd:
                anomalies.append(
                    Anomaly("tactile", tactile, f"pads {odd} do not fit the 30 + 3*taxels layout; using per-pad totals")
                )
        except ValueError as exc:
            anomalies.append(Anomaly("tactile", tactile, f"sensor_names/sensor_lengths unusable ({exc})"))
    group = f[paths.group]
    return Hand(
        side=side,  # type: ignore[arg-type]
        paths=HandPaths(paths.group, joints, handpose, tactile),
        n_frames=n,
        _src=src,
        joint_names=names,
        description=attr_text(group.attrs.get("description", "")),
        tactile_layout=layout,
    )


def _make_object(src: _Source, path: str, n: int, anomalies: list[Anomaly]) -> ObjectTrack | None:
    if _check_rows(src, path, n, 17, "object rows (16 pose values + validity)", anomalies) is None:
        return None
    ds = src.dataset(path)
    group_name = path.split("/")[-2]
    attrs = {**ds.parent.attrs, **ds.attrs}
    return ObjectTrack(
        name=attr_text(attrs.get("obj_name", group_name)),
        object_id=attr_text(attrs.get("obj_id", group_name)),
        path=path,
        n_frames=n,
        _src=src,
    )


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


def _is_rigid(T: np.ndarray, tol: float = 1e-3) -> bool:
    """A 4x4 of finite values, bottom row [0, 0, 0, 1], an orthonormal rotation of determinant +1."""
    if not np.isfinite(T).all() or not np.allclose(T[3], (0.0, 0.0, 0.0, 1.0), atol=tol):
        return False
    R = T[:3, :3]
    return bool(np.allclose(R.T @ R, np.eye(3), atol=tol) and abs(np.linalg.det(R) - 1.0) < tol)


def _read_matrix(src: _Source, path: str | None, shape: tuple[int, int], anomalies: list[Anomaly]) -> np.ndarray | None:
    if path is None:
        return None
    try:
        value = np.asarray(src.dataset(path)[()], dtype=np.float64)
        return value.reshape(shape)
    except (OSError, ValueError, TypeError) as exc:
        anomalies.append(Anomaly("calibration", path, f"expected a {shape[0]}x{shape[1]} matrix ({exc}); ignored"))
        return None


def _inner_extrinsics(src: _Source, path: str | None, anomalies: list[Anomaly]) -> dict[str, np.ndarray]:
    """``inner_extrinsic`` JSON: ``{"left_to_color": 4x4, ...}`` (metres; maps eye coordinates to colour)."""
    if path is None:
        return {}
    try:
        raw = src.dataset(path)[()]
        text = attr_text(raw)
        data = json.loads(text)
        return {k: np.asarray(v, dtype=np.float64).reshape(4, 4) for k, v in data.items() if np.size(v) == 16}
    except (OSError, ValueError, TypeError) as exc:
        anomalies.append(Anomaly("calibration", path, f"expected JSON with 4x4 entries such as left_to_color ({exc})"))
        return {}


def _make_cameras(src: _Source, cam: CameraPaths, episode: Episode, anomalies: list[Anomaly]) -> list[Camera]:
    inner = _inner_extrinsics(src, cam.inner_extrinsic, anomalies)
    if cam.kind == "rgbd" and cam.inner_extrinsic is None:
        anomalies.append(Anomaly("missing", cam.group + "/inner_extrinsic", "no stereo-eye extrinsics"))
    out = []
    for sp in cam.streams:
        name = cam.name if cam.kind == "rgb" else f"{cam.name}/{sp.stream}"
        K = _read_matrix(src, sp.intrinsics, (3, 3), anomalies)
        if sp.data is None:
            anomalies.append(
                Anomaly(
                    "missing",
                    f"{cam.group}/{'' if cam.kind == 'rgb' else sp.stream + '/'}data",
                    f"{name} has no video payload",
                )
            )
        if K is None:
            anomalies.append(Anomaly("missing", f"{name} intrinsics", "no 3x3 intrinsics; camera skipped"))
            continue
        attrs = src.dataset(sp.intrinsics).attrs  # type: ignore[arg-type]
        width = int(parse_floats(attrs.get("width", 0))[0]) if "width" in attrs else int(round(2 * K[0, 2]))
        height = int(parse_floats(attrs.get("height", 0))[0]) if "height" in attrs else int(round(2 * K[1, 2]))
        dist = parse_floats(attrs.get("distortion", "")) if "distortion" in attrs else np.zeros(5)
        if dist.size not in (4, 5, 8, 12, 14):
            anomalies.append(
                Anomaly(
                    "calibration",
                    sp.intrinsics or name,
                    f"distortion has {dist.size} coefficients; expected 4, 5, 8, 12 or 14; ignored",
                )
            )
            dist = np.zeros(5)
        extrinsics = _read_matrix(src, sp.extrinsics, (4, 4), anomalies)
        if extrinsics is not None and not _is_rigid(extrinsics):
            anomalies.append(Anomaly("calibration", sp.extrinsics or name,
                                     f"{name} extrinsics are not a rigid transform (a rotation and a translation; "
                                     f"found {np.array2string(extrinsics[:2], precision=3)}...); ignored"))  # fmt: skip
            extrinsics = None
        relative_to = ""
        if sp.extrinsics is not None:
            relative_to = attr_text(src.dataset(sp.extrinsics).attrs.get("relative_to_who", ""))
        T_color_stream = np.eye(4)
        if cam.kind == "rgbd" and sp.stream != "color":
            key = f"{sp.stream}_to_color"
            if key in inner:
                T_color_stream = inner[key]
            elif extrinsics is None:
                anomalies.append(
                    Anomaly(
                        "calibration",
                        cam.inner_extrinsic or cam.group,
                        f"no {key}: {name} pose taken equal to the colour camera",
                    )
                )
        if cam.kind == "rgb" and extrinsics is None:
            anomalies.append(Anomaly("missing", f"{name} extrinsics", "no 4x4 extrinsics"))
        out.append(
            Camera(
                name=name,
                group=cam.name,
                kind=cam.kind,
                stream=sp.stream,
                width=width,
                height=height,  # type: ignore[arg-type]
                K=K,
                dist=dist,
                extrinsics=extrinsics,
                relative_to=relative_to,
                paths=sp,
                _episode=episode,
                T_color_stream=T_color_stream,
            )
        )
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
