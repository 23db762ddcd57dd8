"""The DF-2 / DF-2R HDF5 layout: known names, their aliases, and probing a file for them.

The vendor's layout varies between releases (README vs code vs real files). Nothing here assumes a
path exists: :func:`probe_layout` looks for each known name and its aliases and records what it found,
so the reader can report exactly what is missing. See ``shared/docs/omnisharing-format.md``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Literal

import h5py
import numpy as np

from .errors import Anomaly, EpisodeError

#: Root groups seen in real files: the toolkit reads ``dataset/observation/...``; some exports are flat.
ROOT_CANDIDATES = ("dataset", "")
HAND_GROUPS = {"right": ("righthand", "right_hand", "rh"), "left": ("lefthand", "left_hand", "lh")}
INNER_EXTRINSIC_ALIASES = ("inner_extrinsic", "inner_extrinsics")
EXTRINSICS_ALIASES = ("extrinsics", "extrinsic")
INTRINSICS_ALIASES = ("intrinsics", "intrinsic")
TIMESTAMP_ALIASES = ("timestamp", "timestamps", "color_timestamp")
RGB_CAMERA_PATTERN = re.compile(r"^RGB_(?:Camera)?(\d+)$")
RGBD_CAMERA_PATTERN = re.compile(r"^RGBD_(?:Camera)?(\w+?)$")
OBJECT_PATTERN = re.compile(r"^obj(?:ect)?_?(\d+)$")
RGBD_STREAMS = ("color", "left", "right")
#: The pose row order DF-2 writes in ``handpose`` attributes (scalar-first quaternion).
HANDPOSE_ORDER = "[x, y, z, qw, qx, qy, qz]"


@dataclass(frozen=True)
class HandPaths:
    """HDF5 paths of one hand's datasets (``None`` where the file has none)."""

    group: str
    joints: str | None
    handpose: str | None
    tactile: str | None


@dataclass(frozen=True)
class StreamPaths:
    """One video stream of a camera: its payload, calibration and clock."""

    stream: str  # "rgb", or "color" / "left" / "right" for RGB-D
    data: str | None
    intrinsics: str | None
    extrinsics: str | None
    timestamp: str | None


@dataclass(frozen=True)
class CameraPaths:
    """A camera group: ``RGB_Camera{i}`` (one stream) or ``RGBD_{i}`` (colour + stereo eyes)."""

    name: str
    kind: Literal["rgb", "rgbd"]
    group: str
    streams: tuple[StreamPaths, ...]
    inner_extrinsic: str | None = None
    aligned_depth: str | None = None


@dataclass
class Layout:
    """What :func:`probe_layout` found, as absolute HDF5 paths."""

    root: str
    observation: str
    action: str | None
    aligned_timestamp: str
    hands: dict[str, HandPaths] = field(default_factory=dict)
    action_hands: dict[str, HandPaths] = field(default_factory=dict)
    objects: list[str] = field(default_factory=list)
    image_group: str | None = None
    cameras: list[CameraPaths] = field(default_factory=list)
    audio: str | None = None
    meta: str | None = None
    anomalies: list[Anomaly] = field(default_factory=list)


def _join(*parts: str) -> str:
    return "/" + "/".join(p.strip("/") for p in parts if p.strip("/"))


def _object_number(data_path: str) -> int:
    """The number in an object track's group name (``.../obj_3/data`` -> 3), for sorting the tracks."""
    match = OBJECT_PATTERN.match(data_path.split("/")[-2])
    assert match is not None, data_path  # only groups whose name matches OBJECT_PATTERN are listed
    return int(match.group(1))


def _first(group: h5py.Group, names: Iterable[str], kind: type | None = None) -> str | None:
    for name in names:
        item = group.get(name)
        if item is not None and (kind is None or isinstance(item, kind)):
            return name
    return None


def _dataset_path(group: h5py.Group, base: str, name: str) -> str | None:
    """``name/data`` (DF-2's wrapping) or a bare dataset ``name``; ``None`` when absent."""
    item = group.get(name)
    if isinstance(item, h5py.Group) and isinstance(item.get("data"), h5py.Dataset):
        return _join(base, name, "data")
    if isinstance(item, h5py.Dataset):
        return _join(base, name)
    return None


def _probe_hands(f: h5py.File, base: str, anomalies: list[Anomaly], *, with_tactile: bool) -> dict[str, HandPaths]:
    group = f[base]
    hands: dict[str, HandPaths] = {}
    for side, aliases in HAND_GROUPS.items():
        name = _first(group, aliases, h5py.Group)
        if name is None:
            anomalies.append(Anomaly("missing", _join(base, aliases[0]), f"no {side}-hand group"))
            continue
        hg = group[name]
        hp = _join(base, name)
        paths = HandPaths(
            group=hp,
            joints=_dataset_path(hg, hp, "joints"),
            handpose=_dataset_path(hg, hp, "handpose"),
            tactile=_dataset_path(hg, hp, "tactile") if with_tactile else None,
        )
        for label, path in (("joints", paths.joints), ("handpose", paths.handpose)):
            if path is None:
                anomalies.append(Anomaly("missing", _join(hp, label, "data"), f"no {side}-hand {label}"))
        if with_tactile and paths.tactile is None:
            anomalies.append(Anomaly("missing", _join(hp, "tactile", "data"), f"no {side}-hand tactile"))
        hands[side] = paths
    return hands


def _probe_stream(group: h5py.Group, base: str, stream: str) -> StreamPaths:
    return StreamPaths(
        stream=stream,
        data=_join(base, "data") if isinstance(group.get("data"), h5py.Dataset) else None,
        intrinsics=_first_path(group, base, INTRINSICS_ALIASES),
        extrinsics=_first_path(group, base, EXTRINSICS_ALIASES),
        timestamp=_first_path(group, base, TIMESTAMP_ALIASES),
    )


def _first_path(group: h5py.Group, base: str, names: Iterable[str]) -> str | None:
    name = _first(group, names, h5py.Dataset)
    return None if name is None else _join(base, name)


def _probe_cameras(f: h5py.File, image_path: str, anomalies: list[Anomaly]) -> list[CameraPaths]:
    image = f[image_path]
    cameras: list[CameraPaths] = []
    for name in sorted(image.keys(), key=_camera_sort_key):
        item = image[name]
        if not isinstance(item, h5py.Group):
            continue
        base = _join(image_path, name)
        if RGB_CAMERA_PATTERN.match(name):
            cameras.append(CameraPaths(name=name, kind="rgb", group=base, streams=(_probe_stream(item, base, "rgb"),)))
        elif RGBD_CAMERA_PATTERN.match(name):
            streams = []
            for stream in RGBD_STREAMS:
                sub = item.get(stream)
                if not isinstance(sub, h5py.Group):
                    anomalies.append(Anomaly("missing", _join(base, stream), f"RGB-D camera has no {stream} stream"))
                    continue
                sp = _probe_stream(sub, _join(base, stream), stream)
                # Per-eye clocks live beside the streams: timestamp (colour), left_timestamp, right_timestamp.
                clock = "timestamp" if stream == "color" else f"{stream}_timestamp"
                if isinstance(item.get(clock), h5py.Dataset):
                    sp = StreamPaths(sp.stream, sp.data, sp.intrinsics, sp.extrinsics, _join(base, clock))
                if sp.extrinsics is None and stream == "color":
                    # Some releases keep the colour extrinsics at the camera level.
                    ext = _first_path(item, base, EXTRINSICS_ALIASES)
                    sp = StreamPaths(sp.stream, sp.data, sp.intrinsics, ext, sp.timestamp)
                streams.append(sp)
            cameras.append(
                CameraPaths(
                    name=name,
                    kind="rgbd",
                    group=base,
                    streams=tuple(streams),
                    inner_extrinsic=_first_path(item, base, INNER_EXTRINSIC_ALIASES),
                    aligned_depth=_first_path(item, base, ("aligned_depth",)),
                )
            )
        else:
            anomalies.append(Anomaly("unknown", base, "group under image/ is not a known camera name"))
    return cameras


def _camera_sort_key(name: str) -> tuple[int, int, str]:
    m = RGB_CAMERA_PATTERN.match(name)
    if m:
        return (0, int(m.group(1)), name)
    m = RGBD_CAMERA_PATTERN.match(name)
    if m:
        return (1, int(m.group(1)) if m.group(1).isdigit() else 0, name)
    return (2, 0, name)


def probe_layout(f: h5py.File, *, file_label: str) -> Layout:
    """Find every known part of a DF-2 / DF-2R file.

    Raises :class:`EpisodeError` only when the file has no observation group or no reference clock; every
    other missing part becomes an :class:`Anomaly` on the returned layout.
    """
    root = None
    for candidate in ROOT_CANDIDATES:
        group = f.get(candidate) if candidate else f
        if isinstance(group, h5py.Group) and isinstance(group.get("observation"), h5py.Group):
            root = _join(candidate) if candidate else ""
            break
    if root is None:
        raise EpisodeError(file_label, "/dataset/observation", "a group holding the episode's observations")
    observation = _join(root, "observation")
    obs = f[observation]
    if not isinstance(obs.get("aligned_timestamp"), h5py.Dataset):
        raise EpisodeError(file_label, _join(observation, "aligned_timestamp"), "an (n,) int64 dataset of microseconds")
    anomalies: list[Anomaly] = []
    layout = Layout(
        root=root or "/",
        observation=observation,
        action=_join(root, "action") if isinstance(f.get(_join(root, "action")), h5py.Group) else None,
        aligned_timestamp=_join(observation, "aligned_timestamp"),
        anomalies=anomalies,
    )
    layout.hands = _probe_hands(f, observation, anomalies, with_tactile=True)
    if layout.action is not None:
        layout.action_hands = _probe_hands(f, layout.action, anomalies, with_tactile=False)
    else:
        anomalies.append(Anomaly("missing", _join(root, "action"), "no action group (action = next state is derived)"))
    layout.objects = sorted(
        (
            _join(observation, name, "data")
            for name in obs
            if OBJECT_PATTERN.match(name) and isinstance(obs[name], h5py.Group) and "data" in obs[name]
        ),
        key=_object_number,
    )
    if isinstance(obs.get("image"), h5py.Group):
        layout.image_group = _join(observation, "image")
        layout.cameras = _probe_cameras(f, layout.image_group, anomalies)
    else:
        anomalies.append(Anomaly("missing", _join(observation, "image"), "no camera group"))
    if isinstance(obs.get("audio"), h5py.Dataset):
        layout.audio = _join(observation, "audio")
    meta = f.get(_join(root, "meta"))
    if isinstance(meta, h5py.Group | h5py.Dataset):
        layout.meta = _join(root, "meta")
    return layout


def attr_text(value: object) -> str:
    """An HDF5 attribute as text: bytes, numpy strings and 1-element object arrays (DF-2 meta) become str."""
    if isinstance(value, np.ndarray):
        if value.size == 1:
            return attr_text(value.reshape(-1)[0])
        return ", ".join(attr_text(v) for v in value.reshape(-1))
    if isinstance(value, bytes | np.bytes_):
        return bytes(value).decode("utf-8", errors="replace")
    return str(value)


def attr_names(value: object) -> list[str]:
    """A names attribute (``joint_names``, ``sensor_names``) as a list of str, whatever its HDF5 type."""
    if value is None:
        return []
    if isinstance(value, str | bytes | np.bytes_):
        text = attr_text(value)
        # Some writers store a Python-list repr or a comma/space separated string.
        return [t for t in re.split(r"[\s,\[\]'\"]+", text) if t] if "," in text or "[" in text else text.split()
    return [attr_text(v) for v in np.asarray(value).reshape(-1)]


_FLOAT = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def parse_floats(value: object) -> np.ndarray:
    """Numbers from an attribute that may be a numeric array or a string such as ``"[k1, k2, ...]"``."""
    if isinstance(value, np.ndarray) and value.dtype.kind in "fiu":
        return value.astype(np.float64).reshape(-1)
    return np.array([float(x) for x in _FLOAT.findall(attr_text(value))], dtype=np.float64)
