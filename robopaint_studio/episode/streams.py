"""The video streams of an episode: per stream its calibration as stored, its clock and its video.

``name`` is ``RGB_Camera{i}`` for an RGB camera and ``RGBD_{i}/{color,left,right}`` for RGB-D streams. A stream's
:class:`~robopaint_studio.camera.Camera` (:meth:`CameraStream.camera`) reads the stored extrinsics under the
episode's convention (``T_world_cam`` or ``T_cam_world``); eyes of an RGB-D camera have no extrinsics of their own:
their pose is the colour pose times ``T_color_stream`` (from ``inner_extrinsic``). Metres, pixels.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Literal, Protocol

import h5py
import numpy as np

from ..camera import Camera
from .clock import Alignment, align_nearest
from .conventions import ExtrinsicsConvention, extrinsics_to_T_world_cam
from .errors import Anomaly, EpisodeError
from .layout import CameraPaths, StreamPaths, attr_text, parse_floats
from .source import EpisodeSource

if TYPE_CHECKING:
    from ..video.stream import VideoStream

__all__ = ["CameraStream", "StreamOwner", "read_camera_streams"]


class StreamOwner(Protocol):
    """What a stream asks of its episode (:class:`~robopaint_studio.episode.reader.Episode`)."""

    extrinsics_convention: ExtrinsicsConvention
    timestamps_us: np.ndarray

    @property
    def label(self) -> str: ...

    def camera(self, name: str) -> CameraStream: ...

    def video(self, name: str, *, proxy: bool = False) -> VideoStream: ...


@dataclass
class CameraStream:
    """One video stream of an episode with its stored calibration and its clock (see the module docstring).

    ``K`` (3, 3) pixels, ``dist`` OpenCV coefficients, ``width`` x ``height`` pixels as stored; ``extrinsics``:
    the stored 4x4 (direction per the episode's convention), None for an RGB-D eye or when missing or unusable.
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
    _episode: StreamOwner = field(repr=False)
    _source: EpisodeSource = field(repr=False)
    T_color_stream: np.ndarray = field(default_factory=lambda: np.eye(4))

    def camera(self, convention: ExtrinsicsConvention | None = None) -> Camera:
        """This stream's camera, posed in the DF-2 world under ``convention`` (default: the episode's);
        :class:`EpisodeError` when it has no extrinsics (nor, for an RGB-D eye, its colour stream)."""
        return Camera(name=self.name, kind=self.kind, K=self.K, dist=self.dist, width=self.width,
                      height=self.height, T_world_cam=self._T_world_cam(convention))  # fmt: skip

    def _T_world_cam(self, convention: ExtrinsicsConvention | None) -> np.ndarray:
        convention = convention or self._episode.extrinsics_convention
        if self.extrinsics is not None:
            return extrinsics_to_T_world_cam(self.extrinsics, convention)
        color = self._episode.camera(f"{self.group}/color")
        if color.extrinsics is None:
            raise EpisodeError(self._episode.label, self.paths.extrinsics or self.group, "camera extrinsics (4x4)")
        return color._T_world_cam(convention) @ self.T_color_stream

    @cached_property
    def timestamps_us(self) -> np.ndarray:
        """(m,) int64 this stream's own clock in microseconds."""
        if self.paths.timestamp is None:
            raise EpisodeError(self._episode.label, self.group + "/timestamp", "an (m,) int64 clock")
        return self._source.read(self.paths.timestamp, expected="(m,) int64 microseconds").astype(np.int64)

    def alignment(self) -> Alignment:
        """Nearest frame of this stream to each observation frame, with the residual in µs."""
        return align_nearest(self._episode.timestamps_us, self.timestamps_us)

    @property
    def has_video(self) -> bool:
        return self.paths.data is not None

    def payload(self) -> h5py.Dataset:
        """The encoded video payload, the 1-D uint8 dataset as stored (read lazily, in blocks, by the decoder
        and the remuxer); :class:`EpisodeError` for a stream without video."""
        if self.paths.data is None:
            raise EpisodeError(self._episode.label, self.group + "/data", "a 1-D uint8 video payload")
        return self._source.dataset(self.paths.data)

    def video(self, *, proxy: bool = False) -> VideoStream:
        """The decoded stream (opened once, cached on the episode); see :meth:`Episode.video`."""
        return self._episode.video(self.name, proxy=proxy)


def _is_rigid(T: np.ndarray, tol: float = 1e-3) -> bool:
    """A 4x4 of finite values, bottom row [0, 0, 0, 1], an orthonormal rotation of determinant +1."""
    if not np.isfinite(T).all() or not np.allclose(T[3], (0.0, 0.0, 0.0, 1.0), atol=tol):
        return False
    R = T[:3, :3]
    return bool(np.allclose(R.T @ R, np.eye(3), atol=tol) and abs(np.linalg.det(R) - 1.0) < tol)


def _read_matrix(
    src: EpisodeSource, path: str | None, shape: tuple[int, int], anomalies: list[Anomaly]
) -> np.ndarray | None:
    if path is None:
        return None
    try:
        value = np.asarray(src.dataset(path)[()], dtype=np.float64)
        return value.reshape(shape)
    except (OSError, ValueError, TypeError) as exc:
        anomalies.append(Anomaly("calibration", path, f"expected a {shape[0]}x{shape[1]} matrix ({exc}); ignored"))
        return None


def _inner_extrinsics(src: EpisodeSource, path: str | None, anomalies: list[Anomaly]) -> dict[str, np.ndarray]:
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


def read_camera_streams(
    src: EpisodeSource, cam: CameraPaths, episode: StreamOwner, anomalies: list[Anomaly]
) -> list[CameraStream]:
    """The streams of camera ``cam`` (its calibration read and checked; problems appended to ``anomalies``,
    a stream without intrinsics left out)."""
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
            CameraStream(
                name=name,
                group=cam.name,
                kind=cam.kind,
                stream=sp.stream,
                width=width,
                height=height,
                K=K,
                dist=dist,
                extrinsics=extrinsics,
                relative_to=relative_to,
                paths=sp,
                _episode=episode,
                _source=src,
                T_color_stream=T_color_stream,
            )
        )
    return out
