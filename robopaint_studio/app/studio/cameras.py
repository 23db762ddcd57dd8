"""The studio's camera actions: which cameras are shown, real cameras' pose overrides, virtual views and the
extrinsics convention, all saved in the episode's sidecar."""

from __future__ import annotations

import numpy as np

from ...review.sidecar import SidecarView
from .core import StudioCore
from .records import ExtrinsicsState

__all__ = ["StudioCameras"]


class StudioCameras(StudioCore):
    """Editing the open episode's cameras (each change saved in its sidecar at once; emits ``cameras``)."""

    def set_cameras_shown(self, names: list[str]) -> None:
        known = {c.name for c in self.cameras()}
        unknown = [n for n in names if n not in known]
        if unknown:
            raise KeyError(f"unknown cameras {unknown}")
        with self._lock:
            self.cameras_shown = list(names)

    def set_camera_pose(self, name: str, T_world_cam: np.ndarray) -> None:
        """Override a real camera's pose (or move a virtual view) in the sidecar, saved at once."""
        ep = self._require()
        self._writable()
        with self._lock:
            view = ep.sidecar.view(name)
            if view is not None:
                ep.sidecar.remove_view(name)
                ep.sidecar.add_view(
                    name, T_world_cam=T_world_cam, K=view.camera.K, width=view.camera.width,
                    height=view.camera.height, dist=view.camera.dist if view.camera.has_distortion else None,
                    created_by=view.created_by, created_at=view.created_at,
                )  # fmt: skip
            else:
                self.camera(name)  # KeyError for an unknown camera
                ep.sidecar.set_camera_pose(name, T_world_cam)
            ep.sidecar.save()
        self._emit("cameras")

    def reset_camera(self, name: str) -> None:
        """Drop a real camera's pose override (the file's calibration again)."""
        ep = self._require()
        self._writable()
        with self._lock:
            if ep.sidecar.reset_camera(name):
                ep.sidecar.save()
        self._emit("cameras")

    def set_extrinsics_convention(self, convention: str | None) -> None:
        """Read the file's extrinsics as ``T_world_cam`` or ``T_cam_world`` (None: the reader's probe),
        recorded in the sidecar."""
        ep = self._require()
        self._writable()
        with self._lock:
            ep.sidecar.set_extrinsics_convention(convention)
            ep.sidecar.save()
            if convention is None:
                probe = ep.episode.extrinsics_probe
                convention = probe.chosen if probe is not None else "T_world_cam"
            ep.episode.set_extrinsics_convention(convention)  # type: ignore[arg-type]
        self._emit("cameras")

    def add_view(self, name: str, *, T_world_cam: np.ndarray, K: np.ndarray, width: int, height: int) -> SidecarView:
        """A virtual camera in the episode's view set (the sidecar), saved at once."""
        ep = self._require()
        self._writable()
        with self._lock:
            view = ep.sidecar.add_view(name, T_world_cam=T_world_cam, K=K, width=width, height=height,
                                       created_by=self.user)  # fmt: skip
            ep.sidecar.save()
        self._emit("cameras")
        return view

    def remove_view(self, name: str) -> None:
        ep = self._require()
        self._writable()
        with self._lock:
            ep.sidecar.remove_view(name)
            ep.sidecar.save()
            self.cameras_shown = [n for n in self.cameras_shown if n != name]
        self._emit("cameras")

    def extrinsics_state(self) -> ExtrinsicsState:
        """How the open episode's camera extrinsics are read, and whether a person should check it: a
        convention set by hand (sidecar) is trusted; the probe's only when it was decisive."""
        ep = self._require()
        probe = ep.episode.extrinsics_probe
        if ep.sidecar.extrinsics_convention is not None:
            return ExtrinsicsState(ep.sidecar.extrinsics_convention, "sidecar", "set by hand, saved in its sidecar")
        if probe is None:
            return ExtrinsicsState(ep.episode.extrinsics_convention, "fixed", "fixed when the episode was opened")
        return ExtrinsicsState(probe.chosen, "probe", probe.describe(), doubtful=not probe.decisive)
