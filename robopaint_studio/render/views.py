"""An episode's view set: its colour cameras (with the sidecar's pose overrides) and the sidecar's virtual
views, as the :class:`~robopaint_studio.camera.Camera` s renders and overlays draw with."""

from __future__ import annotations

from collections.abc import Sequence

from ..camera import Camera
from ..episode import Episode
from ..review.sidecar import EpisodeSidecar

__all__ = ["episode_views", "find_view", "has_video"]


def episode_views(episode: Episode, sidecar: EpisodeSidecar) -> list[Camera]:
    """The colour cameras of ``episode`` (RGB-D eyes are left out; a pose the sidecar overrides is applied and
    the camera marked ``edited``), then the sidecar's virtual views."""
    out = []
    for stream in episode.cameras:
        if stream.kind == "rgbd" and not stream.name.endswith("/color"):
            continue
        camera = stream.camera()
        override = sidecar.camera_pose(stream.name)
        out.append(camera if override is None else camera.with_pose(override))
    out.extend(v.camera for v in sidecar.views)
    return out


def has_video(episode: Episode, camera: Camera) -> bool:
    """``camera`` is a stream of ``episode`` with a video payload (a virtual view has none)."""
    return not camera.is_virtual and episode.camera(camera.name).has_video


def find_view(views: Sequence[Camera], name: str, *, label: str = "episode") -> Camera:
    """The view called ``name``; ``KeyError`` naming the views there are."""
    for v in views:
        if v.name == name:
            return v
    raise KeyError(f"no view {name!r} in {label}; it has {', '.join(v.name for v in views)}")
