"""An episode's view set: its colour cameras (with the sidecar's pose overrides) and the sidecar's virtual
views, as the calibrations renders and overlays draw with."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..episode.reader import Episode
from ..overlay.compose import camera_view
from ..overlay.draw import CameraView
from ..review.sidecar import EpisodeSidecar

__all__ = ["ViewInfo", "episode_views", "find_view"]


@dataclass(frozen=True)
class ViewInfo:
    """One view: a real stream of the episode or a virtual view of the sidecar. ``view``: its calibration as
    drawn (``T_world_cam`` maps camera to world; the sidecar's override applied); ``edited``: pose overridden."""

    name: str
    kind: Literal["rgb", "rgbd", "virtual"]
    view: CameraView
    has_video: bool
    edited: bool = False

    @property
    def paint_kind(self) -> Literal["real", "virtual"]:
        """How a :class:`~robopaint_studio.render.preview.Painter` paints it: over the camera's clean plate
        (``real``) or over the re-projected static scene (``virtual``)."""
        return "virtual" if self.kind == "virtual" else "real"


def episode_views(episode: Episode, sidecar: EpisodeSidecar) -> list[ViewInfo]:
    """The colour cameras of ``episode`` (RGB-D eyes are left out), then the sidecar's virtual views."""
    out = []
    for cam in episode.cameras:
        if cam.kind == "rgbd" and not cam.name.endswith("/color"):
            continue
        view = camera_view(cam)
        override = sidecar.camera_pose(cam.name)
        if override is not None:
            view = dataclasses.replace(view, T_world_cam=override)
        out.append(ViewInfo(cam.name, cam.kind, view, cam.has_video, override is not None))
    for v in sidecar.views:
        dist = v.dist if v.dist is not None else np.zeros(5)
        out.append(ViewInfo(v.name, "virtual", CameraView(v.T_world_cam, v.K, dist, v.width, v.height), False))
    return out


def find_view(views: list[ViewInfo], name: str, *, label: str = "episode") -> ViewInfo:
    for v in views:
        if v.name == name:
            return v
    raise KeyError(f"no view {name!r} in {label}; it has {', '.join(v.name for v in views)}")
