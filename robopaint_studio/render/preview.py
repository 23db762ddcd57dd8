"""Painted frames of an episode: the robot (and the objects) rendered by MuJoCo from a camera, over that
camera's clean plate (a calibrated camera: the person is gone), over the static scene re-projected from an
RGB-D camera, or over the room's aligned 3D Gaussian Splatting scene rendered for the view (which of them:
:mod:`.background_choice`; by default a novel view is painted over the splat when the episode has a splat scene).

    painter = Painter(episode, playback, max_width=640)
    image   = painter.frame(i, episode.camera("RGB_Camera0").camera())     # (h, w, 3) uint8 RGB

A calibrated camera's image already shows the real table, so only the robot and the objects are drawn there,
less what the table (rendered once per view, as depth) hides; over the RGB-D static scene MuJoCo draws the table
too; over a splat (which has the real table) only the robot and the objects, less what the splat's depth hides.
One draw per frame: colour and depth together.

A painter owns GL contexts: create and use it in one thread.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..camera import Camera
from ..episode import Episode
from ..splat import SplatScene, find_splat_scene
from .background import clean_plate, rgbd_background, static_rgbd
from .background_choice import BackgroundChoice, BackgroundKind, check_background, view_background
from .camera import CameraRenderer
from .camera_maps import CameraMaps
from .paint import occluded, paint
from .playback import RobotPlayback
from .robot import GEOM_GROUPS
from .splat_plate import SplatPlate, SplatPlates

__all__ = ["PAINTED_OVER_REAL", "Painter"]

#: geom groups drawn over a calibrated camera's clean plate (its own image shows the table)
PAINTED_OVER_REAL = (GEOM_GROUPS["robot"], GEOM_GROUPS["object"])


class Painter:
    """Paints ``playback``'s robot into the cameras of ``episode``. ``max_width``: output width (px) at most.
    ``rgbd_camera``: the RGB-D colour stream whose static scene backs novel views (default: the first with
    aligned depth). ``background_choice``: what views are painted over (:mod:`.background_choice`);
    ``splat_scene``: the room's aligned splat (default: the nearest ``splat_scene.json`` up from the episode;
    None: no splat). Backgrounds are computed once per camera and size; ``background`` (an image) replaces them
    all.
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
        background_choice: BackgroundChoice = "auto",
        splat_scene: SplatScene | None | Literal["nearest"] = "nearest",
    ) -> None:
        self.episode, self.playback, self.max_width = episode, playback, max_width
        #: what views are painted over (may be changed between frames: the workstation's preview does)
        self.background_choice = check_background(background_choice)
        scene = find_splat_scene(episode.path) if isinstance(splat_scene, str) else splat_scene
        #: the splat scene's plates (None: the episode has no splat scene)
        self.splat_plates = None if scene is None else SplatPlates(scene)
        #: (H, W, 3) uint8 drawn behind every view instead of its own (background swap: e.g. another scene's
        #: clean plate); resized to each view
        self.background_swap = background
        self.renderer = CameraRenderer(playback.scene.model, offsamples=offsamples)
        self._backgrounds: dict[tuple[str, str, int, int], np.ndarray] = {}
        self._table_depths: dict[tuple, np.ndarray] = {}
        self._rgbd_camera = rgbd_camera
        self._static: tuple[np.ndarray, np.ndarray, Camera] | None = None

    def close(self) -> None:
        self.renderer.close()

    def frame(self, i: int, camera: Camera) -> np.ndarray:
        """Frame ``i`` painted from ``camera`` (a camera of the episode or a virtual one) over its background
        (:meth:`background_kind`), at most ``max_width`` wide."""
        v = camera.scaled(self.max_width)
        kind = self.background_kind(v)
        self.playback.set_frame(i)
        data = self.playback.scene.data
        if kind == "rgbd":
            r = self.renderer.render(data, v, rgb=True, depth=True)
            assert r.drawn is not None and r.rgb is not None
            return paint(self.background(v), r.rgb, r.drawn)
        r = self.renderer.render(data, v, rgb=True, depth=True, groups=PAINTED_OVER_REAL)
        assert r.drawn is not None and r.depth is not None and r.rgb is not None
        if kind == "splat":
            plate = self.splat_plate(v)  # a robot behind a splat surface (a wall, the table's edge) is hidden
            return paint(plate.rgb, r.rgb, r.drawn & ~occluded(r.depth, plate.depth))
        return paint(self.background(v), r.rgb, r.drawn & ~occluded(r.depth, self.table_depth(v)))

    def background_kind(self, view: Camera) -> BackgroundKind:
        """What ``view`` is painted over (:func:`~.background_choice.view_background`; with a background image
        swapped in, a calibrated camera is painted as over its clean plate and a virtual view as over the
        RGB-D scene)."""
        if self.background_swap is not None:
            return "rgbd" if view.is_virtual else "clean_plate"
        return view_background(self.background_choice, view=view, has_splat_scene=self.splat_plates is not None)

    def splat_plate(self, view: Camera) -> SplatPlate:
        """The splat scene rendered for ``view`` (its exact camera; once per view, cached); ValueError when the
        episode has no splat scene."""
        if self.splat_plates is None:
            raise ValueError(f"{self.episode.label}: no splat scene to render view {view.name} from")
        return self.splat_plates.plate(view)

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
        """(h, w, 3) uint8 at ``view``'s size: what ``view`` is painted over (:meth:`background_kind`): the clean
        plate of a camera of the episode, the static RGB-D scene or the splat scene seen from ``view``."""
        if self.background_swap is not None:
            return self.background_swap
        kind = self.background_kind(view)
        if kind == "splat":
            return self.splat_plate(view).rgb
        key = (kind, view.name, view.width, view.height)
        bg = self._backgrounds.get(key)
        if bg is None:
            if kind == "clean_plate":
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
