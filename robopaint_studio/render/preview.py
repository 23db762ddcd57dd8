"""Painted frames of an episode: the robot (and the objects) rendered by MuJoCo from a camera, over that
camera's clean plate (a calibrated camera: the person is gone) or over the static scene re-projected from an
RGB-D camera (a novel view).

    painter = Painter(episode, playback, max_width=640)
    image   = painter.frame(i, episode.camera("RGB_Camera0").camera())     # (h, w, 3) uint8 RGB

A calibrated camera's image already shows the real table, so only the robot and the objects are drawn there,
less what the table (rendered once per view, as depth) hides; a novel view draws the table too. One draw per
frame: colour and depth together.

A painter owns GL contexts: create and use it in one thread.
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..episode import Episode
from .background import clean_plate, rgbd_background, static_rgbd
from .camera import CameraRenderer
from .camera_maps import CameraMaps
from .paint import occluded, paint
from .playback import RobotPlayback
from .robot import GEOM_GROUPS

__all__ = ["PAINTED_OVER_REAL", "Painter"]

#: geom groups drawn over a calibrated camera's clean plate (its own image shows the table)
PAINTED_OVER_REAL = (GEOM_GROUPS["robot"], GEOM_GROUPS["object"])


class Painter:
    """Paints ``playback``'s robot into the cameras of ``episode``. ``max_width``: output width (px) at most.
    ``rgbd_camera``: the RGB-D colour stream whose static scene backs novel views (default: the first with
    aligned depth). Backgrounds are computed once per camera and size; ``background`` replaces them all.
    ``offsamples``: MSAA samples (None: the model's; 0 is about twice as fast on a CPU GL, for renders that are
    downscaled afterwards anyway).
    Object colour / texture swaps: :func:`~robopaint_studio.render.paint.set_geom_appearance` on
    ``playback.scene.model`` with ``playback.scene.object_geom_ids[name]``."""

    def __init__(
        self,
        episode: Episode,
        playback: RobotPlayback,
        *,
        max_width: int | None = 640,
        rgbd_camera: str | None = None,
        background: np.ndarray | None = None,
        offsamples: int | None = None,
    ) -> None:
        self.episode, self.playback, self.max_width = episode, playback, max_width
        #: (H, W, 3) uint8 drawn behind every view instead of its own (background swap: e.g. another scene's
        #: clean plate); resized to each view
        self.background_swap = background
        self.renderer = CameraRenderer(playback.scene.model, offsamples=offsamples)
        self._backgrounds: dict[tuple[str, int, int], np.ndarray] = {}
        self._table_depths: dict[tuple, np.ndarray] = {}
        self._rgbd_camera = rgbd_camera
        self._static: tuple[np.ndarray, np.ndarray, Camera] | None = None

    def close(self) -> None:
        self.renderer.close()

    def frame(self, i: int, camera: Camera) -> np.ndarray:
        """Frame ``i`` painted from ``camera``: a camera of the episode (over its clean plate) or a virtual one
        (over the static scene), at most ``max_width`` wide."""
        v = camera.scaled(self.max_width)
        self.playback.set_frame(i)
        data = self.playback.scene.data
        if not v.is_virtual:
            r = self.renderer.render(data, v, rgb=True, depth=True, groups=PAINTED_OVER_REAL)
            assert r.drawn is not None and r.depth is not None and r.rgb is not None
            mask = r.drawn & ~occluded(r.depth, self.table_depth(v))
        else:
            r = self.renderer.render(data, v, rgb=True, depth=True)
            assert r.drawn is not None and r.rgb is not None
            mask = r.drawn
        return paint(self.background(v), r.rgb, mask)

    def table_depth(self, view: Camera) -> np.ndarray:
        """(h, w) float32 camera-z depth of the scene's table seen from ``view`` (inf where it is not seen):
        the table stands still, so it is rendered once per view."""
        key = (CameraMaps.key(view), np.asarray(view.T_world_cam, dtype=np.float64).tobytes())
        depth = self._table_depths.get(key)
        if depth is None:
            r = self.renderer.render(
                self.playback.scene.data, view, rgb=False, depth=True, groups=(GEOM_GROUPS["table"],)
            )
            assert r.depth is not None and r.drawn is not None
            depth = np.where(r.drawn, r.depth, np.float32(np.inf)).astype(np.float32)
            if len(self._table_depths) >= 8:  # views being edited: keep a few, not every pose tried
                self._table_depths.clear()
            self._table_depths[key] = depth
        return depth

    def depth(self, i: int, camera: Camera) -> np.ndarray:
        """(h, w) float32 camera-z depth of the robot scene at frame ``i`` (metres)."""
        v = camera.scaled(self.max_width)
        self.playback.set_frame(i)
        r = self.renderer.render(self.playback.scene.data, v, rgb=False, depth=True)
        assert r.depth is not None  # asked for with depth=True
        return r.depth

    def background(self, view: Camera) -> np.ndarray:
        """(h, w, 3) uint8 at ``view``'s size: the clean plate of a camera of the episode, or the static RGB-D
        scene seen from a virtual ``view``."""
        if self.background_swap is not None:
            return self.background_swap
        key = (view.name, view.width, view.height)
        bg = self._backgrounds.get(key)
        if bg is None:
            if not view.is_virtual:
                bg = clean_plate(self.episode, view.name, max_width=view.width)
            else:
                colour, depth, src = self._static_scene()
                bg = rgbd_background(colour, depth, src, view)[0]
            self._backgrounds[key] = bg
        return bg

    def _static_scene(self) -> tuple[np.ndarray, np.ndarray, Camera]:
        if self._static is None:
            name = self._rgbd_camera or next(
                (c.name for c in self.episode.layout.cameras if c.aligned_depth), None
            )
            if name is None:
                raise ValueError(f"{self.episode.label}: no RGB-D camera with aligned depth to back a novel view")
            colour, depth = static_rgbd(self.episode, name)
            cam = self.episode.camera(name if "/" in name else f"{name}/color")
            src = cam.camera().scaled(depth.shape[1])
            self._static = (colour, depth, src)
        return self._static
