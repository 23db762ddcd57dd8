"""The studio's frames: the current frame, the solution shown at a frame and the camera images with their
overlays (one thread per camera)."""

from __future__ import annotations

import time

import numpy as np

from ...camera import Camera
from ...overlay.compose import (
    compose_camera_view,
    placeholder_image,
    render_camera_thumbnail,
)
from ...overlay.frame_geometry import FrameGeometry, frame_geometry
from ...retarget import (
    FrameSolution,
)
from .core import StudioCore
from .records import FrameView

__all__ = ["StudioFrames"]


class StudioFrames(StudioCore):
    """The frame shown and what is drawn for it."""

    def set_frame(self, frame: int) -> int:
        ep = self._require()
        with self._lock:
            self.frame = int(np.clip(frame, 0, ep.n_frames - 1))
            return self.frame

    def solution_at(self, frame: int) -> dict[str, FrameSolution]:
        """The DexH13 solution shown at ``frame`` for the current parameters: the complete episode
        solution's frame when there is one, else a live solve warm-started from its neighbour."""
        ep = self._require()
        return ep.session.solve_current(frame, self.params)

    def frame_view(self, frame: int | None = None, *, cameras: list[str] | None = None) -> FrameView:
        """Everything shown for ``frame`` (default: the current one): geometry, solution and the images of
        ``cameras`` (default: those shown) with the overlays of :attr:`layers`."""
        ep = self._require()
        i = self.frame if frame is None else int(frame)
        t0 = time.perf_counter()
        solution = self.solution_at(i)
        t1 = time.perf_counter()
        geometry = frame_geometry(ep.episode, i, models=ep.models, solution=solution)
        t2 = time.perf_counter()
        images = self.camera_images(i, geometry, cameras=cameras)
        t3 = time.perf_counter()
        return FrameView(i, geometry, solution, images, {"solve": t1 - t0, "geometry": t2 - t1, "images": t3 - t2})

    def camera_images(
        self, frame: int, geometry: FrameGeometry | None, *, cameras: list[str] | None = None
    ) -> dict[str, np.ndarray]:
        """``{name: image}`` of ``cameras`` (default: those shown) at ``frame`` with the overlays of ``geometry``."""
        names = self.cameras_shown if cameras is None else cameras
        infos = {c.name: c for c in self.cameras()}
        shown = [infos[name] for name in names if name in infos]
        # one thread per camera: JPEG / video decoding and OpenCV drawing release the interpreter
        futures = [self._pool.submit(self.camera_image, cam, frame, geometry) for cam in shown]
        return {cam.name: f.result() for cam, f in zip(shown, futures, strict=True)}

    def camera_image(self, camera: Camera, frame: int, geometry: FrameGeometry | None) -> np.ndarray:
        """One camera's picture at ``frame`` with the overlays (a virtual view: overlays on a dark canvas)."""
        ep = self._require()
        if camera.is_virtual:
            v = camera
            w = min(self.max_width, v.width)
            h = max(2, round(v.height * w / v.width))
            canvas = placeholder_image(w, h, []) if geometry is None else np.full((h, w, 3), 32, np.uint8)
            if geometry is None:
                return canvas
            return compose_camera_view(canvas, v, geometry, layers=self.layers, scale=w / v.width)
        return render_camera_thumbnail(
            ep.episode, camera.name, frame, geometry, max_width=self.max_width, layers=self.layers,
            proxy=self.proxy, view=camera,
        )  # fmt: skip
