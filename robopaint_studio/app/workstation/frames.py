"""The workstation's frame worker: one frame of the open episode shown everywhere (3D scene, robot, the physics
check's ghost, time label, the camera views grid, the frustum textures, the painted preview, the plots' marker).

It runs on the renderer's thread (:class:`~.renderer.LatestWorker`, latest wins): while scrubbing, work that
a newer waiting frame would replace at once is skipped.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import replace
from types import MappingProxyType

import numpy as np
import viser

from ...render.background_choice import BackgroundError, check_background
from ...render.preview import Painter
from ..panels.physics import fill_physics_plot
from ..panels.tuning import fill_plots
from ..text import md_text
from .core import WorkstationCore

__all__ = ["BACKGROUND_NAMES", "NONE", "PLOT_PERIOD_S", "FrameRendering"]

NONE = "(none)"
#: what the preview status says a view was painted over
BACKGROUND_NAMES = {"clean_plate": "its clean plate", "rgbd": "the RGB-D static scene", "splat": "the room splat"}
#: plots are redrawn at most this often while scrubbing or playing (seconds)
PLOT_PERIOD_S = 0.25


class FrameRendering(WorkstationCore):
    """Renders the frames the frame worker is asked for (``renderer.submit(frame)``; None: shutting down)."""

    def _init_rendering(self) -> None:
        self._painter: Painter | None = None
        #: the last painted preview (h, w, 3) uint8
        self.last_paint: np.ndarray | None = None
        self._image_handles: dict[str, viser.GuiImageHandle] = {}
        #: the floating panel showing one camera large (None: none)
        self._enlarged: tuple[str, viser.PanelHandle, viser.GuiImageHandle] | None = None
        self._plot_at = 0.0

    @property
    def painter(self) -> Painter | None:
        """The painted preview's painter (it keeps its GL contexts and background plates between frames);
        None until the first frame is painted."""
        return self._painter

    @property
    def camera_view_images(self) -> Mapping[str, viser.GuiImageHandle]:
        """The camera views grid, read-only: camera name -> its image in the "Camera views" folder."""
        return MappingProxyType(self._image_handles)

    def _render(self, frame: int | None) -> None:
        if frame is None:  # shutting down
            if self._painter is not None:
                self._painter.close()
                self._painter = None
            return
        if self.studio.current is None or self.scene is None:
            return
        # the 3D scene and the time label first (cheap), the camera images after (decoding and drawing them
        # takes longer): while scrubbing, a newer frame that waits by then gets the images instead
        view = self.studio.frame_view(frame, cameras=[])
        ep = self.studio.current
        playback, robot_view = self.studio.robot, self.robot_view
        with self.server.atomic():
            self.scene.update(view.geometry)
            if self.ghost is not None:
                self.ghost.show(self.studio.ghost_pose(frame))
            if playback is not None and robot_view is not None and robot_view.scene is playback.scene:
                playback.set_frame(frame)
                robot_view.update()
            t = (ep.episode.timestamps_us[frame] - ep.episode.timestamps_us[0]) * 1e-6
            self.timeline.time_label.content = f"t = {t:.2f} s / {ep.episode.duration_s:.2f} s, frame {frame}"
        if self.renderer.has_pending:
            self.last_view = view
            return
        images = self.studio.camera_images(frame, view.geometry)
        view = replace(view, images=images)
        # scrubbing: a newer frame waits, so the frustum textures, the painted preview and the plots' marker
        # (seen once the timeline rests) are left for it
        settled = not self.renderer.has_pending
        with self.server.atomic():
            self._show_images(images)
            if settled and self.scene.layers.camera_images:
                self.scene.set_camera_images(images)
        self.last_view = view
        if not settled:
            return
        self._paint(frame)
        now = time.perf_counter()
        if now - self._plot_at > PLOT_PERIOD_S:
            self._plot_at = now
            fill_plots(self.tuning, self.studio.series, frame)
            fill_physics_plot(self.physics_plot, self.studio.physics_run, frame)

    def _paint(self, frame: int) -> None:
        """The painted preview of ``frame`` (render thread: the painter's GL contexts live here)."""
        playback, name = self.studio.robot, self.preview_camera.value
        if not self.preview_on.value or playback is None or name == "(none)" or self.studio.current is None:
            return
        if self._painter is not None and self._painter.playback.scene is playback.scene:
            self._painter.playback = playback  # a re-solve on the same robot scene: keep its GL contexts and plates
        else:
            if self._painter is not None:
                self._painter.close()
            self._painter = Painter(self.studio.current.episode, playback, max_width=self.studio.max_width)
        self._painter.background_choice = check_background(self.preview_background.value)
        try:
            cam = self.studio.camera(name)
        except KeyError:
            self.preview_status.content = f"{md_text(name)}: no such camera in this episode (frame {frame} not painted)"
            return
        t0 = time.perf_counter()
        try:
            image = self._painter.frame(frame, cam)
        except BackgroundError as exc:  # e.g. a clean plate asked of a virtual view: said where it is asked
            self.preview_status.content = f"{md_text(str(exc))} (frame {frame} not painted)"
            return
        self.preview_image.image = image
        self.last_paint = image
        ms = (time.perf_counter() - t0) * 1000
        over = BACKGROUND_NAMES[self._painter.background_kind(cam.scaled(self.studio.max_width))]
        self.preview_status.content = f"{md_text(name)} over {over}, frame {frame}: painted in {ms:.0f} ms"

    def _show_images(self, images: dict[str, np.ndarray]) -> None:
        stale = set(self._image_handles) - set(images)
        for name in stale:
            self._image_handles.pop(name).remove()
        for name, img in images.items():
            label = name + (" (edited)" if name in self._edited else "")
            h = self._image_handles.get(name)
            if h is None:
                with self.views_folder:
                    self._image_handles[name] = self.server.gui.add_image(img, label=label, format="jpeg",
                                                                          jpeg_quality=80)  # fmt: skip
            else:
                h.image = img
                if h.label != label:
                    h.label = label
        if self._enlarged is not None and self._enlarged[0] in images:
            self._enlarged[2].image = images[self._enlarged[0]]
        options = (NONE, *images)
        if tuple(self.enlarge.options) != options:
            self.enlarge.options = options

    def show_enlarged(self, name: str) -> None:
        """One camera view large, in a floating panel that follows the timeline (``(none)``: closed)."""
        if self._enlarged is not None:
            self._enlarged[1].remove()
            self._enlarged = None
        last = self.last_view
        if name == NONE or last is None or name not in last.images:
            return
        panel = self.server.gui.add_panel()
        with panel.add_tab(name):
            image = self.server.gui.add_image(last.images[name], label=None, format="jpeg", jpeg_quality=85)
        panel.float(width=720)
        self._enlarged = (name, panel, image)
