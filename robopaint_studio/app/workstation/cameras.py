"""The workstation's cameras: which the grid shows and with which overlays, one camera's pose (fields or a
gizmo on its frustum; saved in the episode's sidecar), the extrinsics convention and its warning banner, and
virtual views made from the browser's viewpoint."""

from __future__ import annotations

import numpy as np
import viser

from ...geometry import matrix_to_pose7_wxyz, pose7_wxyz_to_matrix
from ...overlay.compose import OverlayLayers
from ..panels.cameras import AUTO, fill_pose_fields, fill_shown
from ..text import md_text
from .core import WorkstationCore

__all__ = ["CameraEditing"]


class CameraEditing(WorkstationCore):
    """The Cameras tab's actions and what shows the cameras' state (the panel, the banner, the frustums)."""

    def _init_cameras(self) -> None:
        self._gizmo: viser.TransformControlsHandle | None = None
        self._edited = set()

    def set_layers(self, layers: OverlayLayers) -> None:
        self.studio.layers = layers
        self.renderer.submit(self.studio.frame)

    def set_cameras_shown(self, names: list[str]) -> None:
        self.studio.set_cameras_shown(names)
        self.renderer.submit(self.studio.frame)

    def _fill_camera_panel(self) -> None:
        names = tuple(c.name for c in self.studio.cameras()) or ("(none)",)
        h = self.cameras
        h.camera.options = names
        if h.camera.value not in names:
            h.camera.value = names[0]
        self.preview_camera.options = names
        if self.preview_camera.value not in names:
            shown = self.studio.cameras_shown
            self.preview_camera.value = shown[0] if shown else names[0]
        fill_shown(self.server.gui, h, self, names=[c.name for c in self.studio.cameras()],
                   shown=self.studio.cameras_shown)  # fmt: skip
        self.select_camera(h.camera.value)

    def select_camera(self, name: str) -> None:
        if self.studio.current is None or name == "(none)":
            return
        try:
            cam = self.studio.camera(name)
        except KeyError:
            return
        fill_pose_fields(self.cameras, cam.T_world_cam)
        self.cameras.remove_view.visible = cam.is_virtual  # only a virtual view can be removed
        K = cam.K
        self.cameras.info.content = (
            f"**{md_text(cam.name)}** ({cam.kind}{', edited' if cam.edited else ''})"
            f" {cam.width}x{cam.height}, fx {K[0, 0]:.1f} fy {K[1, 1]:.1f}"
        )
        if self._gizmo is not None:
            self.show_gizmo(True)

    def set_camera_pose(self, name: str, T_world_cam: np.ndarray) -> None:
        self.act(lambda s: s.set_camera_pose(name, T_world_cam))

    def reset_camera(self, name: str) -> None:
        self.act(lambda s: s.reset_camera(name))
        self.select_camera(name)

    def set_convention(self, convention: str | None) -> None:
        """Read the episode's extrinsics one way (None: the probe's choice); saved in its sidecar."""
        self.act(lambda s: s.set_extrinsics_convention(convention))
        self.select_camera(self.cameras.camera.value)
        self._refresh_banner()

    def _refresh_banner(self) -> None:
        """The camera convention in use and how it was chosen; a warning banner with a one-click choice when
        the probe could not tell (the overlays are then likely far off)."""
        if self.studio.current is None:
            self.banner.visible = self.banner_choice.visible = False
            return
        state = self.studio.extrinsics_state()
        self.cameras.convention_info.content = f"In use: **{state.convention}** ({md_text(state.detail)})"
        shown = AUTO if state.source == "probe" else state.convention
        if self.cameras.convention.value != shown:
            self._editing_fields = True  # showing the state is not a choice
            try:
                self.cameras.convention.value = shown
            finally:
                self._editing_fields = False
        self.banner.content = (
            "**Check the camera convention.** The probe could not tell how this episode stores its camera"
            f" extrinsics and guessed **{state.convention}**; if the overlays are off, choose the other one below"
            f" (saved in its sidecar). Probe: {md_text(state.detail)}"
        )
        self.banner.visible = self.banner_choice.visible = state.doubtful

    def on_convention_field(self, convention: str | None) -> None:
        if not self._editing_fields:
            self.set_convention(convention)

    def show_gizmo(self, on: bool) -> None:
        """A transform gizmo at the selected camera; dragging it moves (and saves) that camera's pose."""
        if self._gizmo is not None:
            self._gizmo.remove()
            self._gizmo = None
        name = self.cameras.camera.value
        if not on or self.studio.current is None or name == "(none)":
            return
        pose = matrix_to_pose7_wxyz(self.studio.camera(name).T_world_cam[None])[0]
        gizmo = self.server.scene.add_transform_controls(
            "/camera_gizmo", scale=0.15, position=tuple(pose[:3]), wxyz=tuple(pose[3:])
        )

        @gizmo.on_drag_end
        def _(_: viser.TransformControlsEvent) -> None:
            T = pose7_wxyz_to_matrix(np.concatenate([gizmo.position, gizmo.wxyz])[None])[0]
            self.set_camera_pose(name, T)
            fill_pose_fields(self.cameras, T)

        self._gizmo = gizmo

    def new_view_from_viewport(self, name: str, client: viser.ClientHandle | None) -> None:
        """A virtual camera at the browser's current viewpoint (pose, vertical fov, the canvas aspect). The
        browser's camera then steps back along its view, so the new frustum is seen rather than covering the
        3D view, and the name field offers the next free name."""
        if client is None or not name or self.studio.current is None:
            return
        if name in {c.name for c in self.studio.cameras()}:
            self._report(ValueError(f"a camera or view named {name!r} exists already; choose another name"))
            # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
            self.cameras.view_name.value = self._free_view_name()  # type: ignore[misc]
            return
        cam = client.camera
        T = pose7_wxyz_to_matrix(np.concatenate([cam.position, cam.wxyz])[None])[0]  # viser: OpenCV axes
        width = 640
        height = max(2, round(width / max(cam.aspect, 1e-3)))
        f = 0.5 * height / np.tan(0.5 * cam.fov)
        K = np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])
        if self.act(lambda s: s.add_view(name, T_world_cam=T, K=K, width=width, height=height)) is None:
            return
        if name in self.cameras.camera.options:
            self.cameras.camera.value = name
        # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
        self.cameras.view_name.value = self._free_view_name()  # type: ignore[misc]
        client.camera.position = np.asarray(cam.position) - 0.35 * T[:3, 2]  # OpenCV axes: +z looks ahead

    def _free_view_name(self) -> str:
        taken = {c.name for c in self.studio.cameras()} if self.studio.current is not None else set()
        return next(f"view_{k}" for k in range(1, len(taken) + 2) if f"view_{k}" not in taken)

    def remove_view(self, name: str) -> None:
        self.act(lambda s: s.remove_view(name))

    def _on_cameras(self) -> None:
        if self.scene is None or self.studio.current is None:
            return
        cameras = self.studio.cameras()
        if tuple(c.name for c in cameras) != tuple(self.cameras.camera.options):
            self._fill_camera_panel()  # a view was added or removed
        self.scene.set_camera_poses({c.name: c for c in cameras}, edited={c.name for c in cameras if c.edited})
        self._edited = {c.name for c in cameras if c.edited}
        self.renderer.submit(self.studio.frame)

