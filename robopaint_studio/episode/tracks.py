"""The per-frame tracks of an episode: its hands (glove in DF-2, robot hand in DF-2R; joints, wrist pose,
tactile) and its tracked objects, read lazily by frame range.

Frames and units: every pose is a 4x4 ``T_world_x`` in the DF-2 world (origin at ``RGBD_0``), metres, radians.
Stored quaternions are ``wxyz``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..geometry import pose7_wxyz_to_matrix
from .errors import Anomaly, EpisodeError
from .layout import HandPaths, attr_names, attr_text, parse_floats
from .source import EpisodeSource, Frames, normalise_frames
from .tactile import PadFrames, TactileLayout, decode_pad

__all__ = ["Hand", "ObjectTrack", "check_rows", "read_hand", "read_object_track"]


@dataclass
class Hand:
    """One hand's stream (glove in DF-2, robot hand in DF-2R), observation or action."""

    side: Literal["right", "left"]
    paths: HandPaths
    n_frames: int
    _src: EpisodeSource = field(repr=False)
    joint_names: list[str] = field(default_factory=list)
    description: str = ""
    tactile_layout: TactileLayout | None = None

    # -- joints -------------------------------------------------------------------------------------
    def joints(self, frames: Frames | None = None) -> np.ndarray:
        """(n, J) float64 joint angles in radians, in stored order (see ``joint_names``)."""
        if self.paths.joints is None:
            raise EpisodeError(self._src.label, self.paths.group + "/joints/data", "an (n, J) joints dataset")
        sel = normalise_frames(frames, self.n_frames)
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
        sel = normalise_frames(frames, self.n_frames)
        return self._src.read(self.paths.handpose, sel, expected="(n, 7) float poses").astype(np.float64)

    def T_world_wrist(self, frames: Frames | None = None) -> np.ndarray:
        """(n, 4, 4) wrist poses in the DF-2 world; NaN where the stored pose is not finite."""
        return pose7_wxyz_to_matrix(self.handpose(frames))

    # -- tactile --------------------------------------------------------------------------------------
    def tactile_rows(self, frames: Frames | None = None) -> np.ndarray:
        """(n, width) raw tactile rows."""
        if self.paths.tactile is None:
            raise EpisodeError(self._src.label, self.paths.group + "/tactile/data", "an (n, W) tactile dataset")
        sel = normalise_frames(frames, self.n_frames)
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
    _src: EpisodeSource = field(repr=False)

    def _rows(self, frames: Frames | None) -> np.ndarray:
        sel = normalise_frames(frames, self.n_frames)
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


def check_rows(
    src: EpisodeSource, path: str | None, n: int, width: int | None, what: str, anomalies: list[Anomaly]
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


def read_hand(src: EpisodeSource, side: str, paths: HandPaths, n: int, anomalies: list[Anomaly]) -> Hand:
    """The hand ``side`` of an ``n``-frame episode: its datasets checked (unusable ones left out, with an
    anomaly), its joint names and tactile layout read from their attributes."""
    f = src.file
    joints = check_rows(src, paths.joints, n, None, "joint angles", anomalies)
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
    handpose = check_rows(src, paths.handpose, n, 7, "[x, y, z, qw, qx, qy, qz] poses", anomalies)
    if handpose is not None:
        order = attr_text(f[handpose].attrs.get("order", "")).replace(" ", "")
        if order and order != "[x,y,z,qw,qx,qy,qz]":
            anomalies.append(
                Anomaly("order", handpose, f"pose order attribute is {order!r}; read as x,y,z,qw,qx,qy,qz")
            )
    tactile = check_rows(src, paths.tactile, n, None, "tactile", anomalies)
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


def read_object_track(src: EpisodeSource, path: str, n: int, anomalies: list[Anomaly]) -> ObjectTrack | None:
    """The object track at ``path`` (``obj_name`` / ``obj_id`` attributes), None when its rows are unusable."""
    if check_rows(src, path, n, 17, "object rows (16 pose values + validity)", anomalies) is None:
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
