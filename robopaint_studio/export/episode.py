"""Adapter: a robot-replayed episode (:func:`~robopaint_studio.render.episode_video.replay_hand` +
:class:`~robopaint_studio.render.preview.Painter`) as :class:`~robopaint_studio.export.lerobot.EpisodeData`.

Frames: ``T_world_robotbase = inv(scene.T_robotbase_world)`` (robot base -> DF-2 world, 4x4, m) goes to the
writer, which expresses the wrist in the base frame. Images are painted lazily by :class:`PaintedFrames`, one
source per view: picklable, so the writer paints the views in worker processes (MuJoCo holds the interpreter
while it draws, so threads would take turns). Each is fitted to ``size`` = (height, width) px by ``fit``:

* ``pad`` (default): the whole view at its own aspect, centred, black bars (what openpi's ``resize_with_pad``
  does, so a policy that pads sees the same image);
* ``crop``: the centre of the view filling the frame (the sides, or top and bottom, are cut);
* ``stretch``: the whole view resized to the frame (its aspect changes).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, Literal

import cv2
import numpy as np

from robopaint_studio.camera import Camera
from robopaint_studio.geometry import invert_transform

from .features import HandArrays
from .lerobot import EpisodeData

if TYPE_CHECKING:
    from ..episode import Episode, ExtrinsicsConvention
    from ..render.background_choice import BackgroundChoice
    from ..render.playback import RobotPlayback

__all__ = [
    "FITS",
    "PaintedFrames",
    "check_fit",
    "episode_data_from_playback",
    "fit_frame",
    "nominal_fps",
    "prepare_view",
    "render_width",
]

Fit = Literal["pad", "crop", "stretch"]
FITS: tuple[Fit, ...] = ("pad", "crop", "stretch")


def nominal_fps(measured: float) -> float:
    """The recording's nominal frame rate: the measured one (frames over clock span, e.g. 29.9983) rounded to
    the whole number within 0.5 %. LeRobot loaders match parquet timestamps ``k / fps`` against the video's
    frame times within 1e-4 s, so both must use the same exact rate (a 30.0002 Hz timeline drifts 0.2 ms
    from a 30 Hz video over 30 s)."""
    whole = round(measured)
    return float(whole) if whole > 0 and abs(measured - whole) <= 0.005 * measured else measured


def check_fit(fit: str) -> Fit:
    """``fit`` when it is one of :data:`FITS`; else ValueError naming them."""
    if fit not in FITS:
        raise ValueError(f"fit must be one of {', '.join(FITS)}, not {fit!r}")
    return fit


def render_width(view_size: tuple[int, int], size: tuple[int, int], fit: Fit) -> int:
    """The width (px) to paint a ``view_size`` = (width, height) view at, for a ``size`` = (height, width)
    frame fitted by ``fit`` (the view's aspect kept; :func:`fit_frame` finishes the job)."""
    (vw, vh), (h, w) = view_size, size
    check_fit(fit)
    # pad: the view inside the frame; crop and stretch: at least as large as the frame both ways
    scale = min(w / vw, h / vh) if fit == "pad" else max(w / vw, h / vh)
    return max(2, min(vw, math.ceil(vw * scale - 1e-9)))


def fit_frame(image: np.ndarray, size: tuple[int, int], fit: Fit) -> np.ndarray:
    """(h, w, 3) uint8 ``image`` fitted into a ``size`` = (height, width) frame (see the module's ``fit``)."""
    h, w = size
    ih, iw = image.shape[:2]
    if (ih, iw) == (h, w):
        return np.ascontiguousarray(image)
    if fit == "stretch":
        return cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
    scale = min(w / iw, h / ih) if fit == "pad" else max(w / iw, h / ih)
    if abs(scale - 1.0) > 1e-9:
        nw, nh = max(1, round(iw * scale)), max(1, round(ih * scale))
        image = cv2.resize(image, (nw, nh), interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
        ih, iw = image.shape[:2]
    out = np.zeros((h, w, 3), dtype=np.uint8)
    # centre the image in the frame (pad) or the frame in the image (crop)
    yd, ys = max(0, (h - ih) // 2), max(0, (ih - h) // 2)
    xd, xs = max(0, (w - iw) // 2), max(0, (iw - w) // 2)
    ch, cw = min(ih - ys, h - yd), min(iw - xs, w - xd)
    out[yd : yd + ch, xd : xd + cw] = image[ys : ys + ch, xs : xs + cw]
    return out


@dataclasses.dataclass(frozen=True)
class PaintedFrames:
    """The ``n`` painted frames of one view of an episode, each (h, w, 3) uint8 RGB at ``size`` = (h, w).

    Iterating opens the episode at ``episode_path`` (with ``extrinsics_convention`` when given), paints with a
    :class:`~robopaint_studio.render.preview.Painter` of its own on its own ``MjData`` (GL contexts and MuJoCo
    state are never shared) and yields frames one by one. Picklable (``spawnable``): a writer may iterate it in
    a worker process. ``offsamples``: MSAA samples (default 0: twice as fast on a CPU GL; the robot's outline is
    feathered into the plate by the painting anyway, and training images are small). ``frames``: the playback
    frames painted, in order (None: all); the others are left out of the episode (non-finite values).
    ``background``: what the view is painted over (:mod:`~robopaint_studio.render.background_choice`; the splat
    scene is the nearest ``splat_scene.json`` up from the episode).
    """

    episode_path: Path
    playback: RobotPlayback
    view: Camera
    size: tuple[int, int]
    fit: Fit = "pad"
    extrinsics_convention: ExtrinsicsConvention | None = None
    offsamples: int | None = 0
    frames: tuple[int, ...] | None = None
    background: BackgroundChoice = "auto"
    spawnable: ClassVar[bool] = True

    @property
    def n_frames(self) -> int:
        return int(self.playback.n_frames) if self.frames is None else len(self.frames)

    def _indices(self) -> Iterator[int]:
        return iter(range(int(self.playback.n_frames)) if self.frames is None else self.frames)

    def __iter__(self) -> Iterator[np.ndarray]:
        from ..episode import open_episode
        from ..render.preview import Painter

        v = self.view
        own = self.playback.with_own_data()
        width = render_width((v.width, v.height), self.size, self.fit)
        with open_episode(self.episode_path) as episode:
            if self.extrinsics_convention is not None:
                episode.set_extrinsics_convention(self.extrinsics_convention)
            painter = Painter(episode, own, max_width=width, offsamples=self.offsamples,
                              background_choice=self.background)
            try:
                for i in self._indices():
                    yield fit_frame(painter.frame(i, v), self.size, self.fit)
            finally:
                painter.close()


def prepare_view(episode_path: Path, view: Camera, size: tuple[int, int], fit: Fit,
                 extrinsics_convention: ExtrinsicsConvention | None = None,
                 background: BackgroundChoice = "auto") -> None:  # fmt: skip
    """Make (and cache on disk) the clean plate or the splat plate a :class:`PaintedFrames` of ``view`` will
    paint over, ahead of time: an exporter runs this in a worker while it retargets. The RGB-D background
    needs nothing."""
    from ..episode import open_episode
    from ..render.background import clean_plate
    from ..render.background_choice import view_background
    from ..render.splat_plate import SplatPlates
    from ..splat import find_splat_scene

    scene = find_splat_scene(episode_path)
    kind = view_background(background, view=view, has_splat_scene=scene is not None)
    width = render_width((view.width, view.height), size, fit)
    if kind == "splat" and scene is not None:
        SplatPlates(scene).plate(view.scaled(width))
    if kind != "clean_plate":
        return
    with open_episode(episode_path) as episode:
        if extrinsics_convention is not None:
            episode.set_extrinsics_convention(extrinsics_convention)
        clean_plate(episode, view.name, max_width=width)


def episode_data_from_playback(
    episode: Episode,
    playback: RobotPlayback,
    views: list[Camera],
    *,
    side: str = "right",
    size: tuple[int, int] = (224, 224),
    fit: Fit = "pad",
    tactile: np.ndarray | None = None,
    tactile_names: tuple[str, ...] = (),
    task: str | None = None,
    keep: np.ndarray | None = None,
    background: BackgroundChoice = "auto",
) -> EpisodeData:
    """``episode`` (an open :class:`~robopaint_studio.episode.reader.Episode`), its ``playback``
    (:class:`~robopaint_studio.render.playback.RobotPlayback` of hand ``side``) and the ``views``
    (:class:`~robopaint_studio.camera.Camera`) to export as ``observation.images.<name>`` (``/`` in a
    name becomes ``_``), each a :class:`PaintedFrames` at ``size`` fitted by ``fit``. ``tactile``
    (n, n_pads): per-pad totals of the DexH13 tactile signals, optional. ``keep``: the frames exported, in order
    (None: all); the others are left out of every feature and view alike. ``background``: what the views are
    painted over (:mod:`~robopaint_studio.render.background_choice`)."""
    check_fit(fit)
    scene = playback.scene
    path = Path(episode.path)
    convention = getattr(episode, "extrinsics_convention", None)
    frames = None if keep is None else tuple(int(i) for i in keep)
    sel = slice(None) if keep is None else np.asarray(keep, dtype=np.int64)
    images: dict[str, Iterable[np.ndarray]] = {
        v.name.replace("/", "_"): PaintedFrames(path, playback, v, size, fit, convention, frames=frames,
                                                background=background)
        for v in views
    }  # fmt: skip
    return EpisodeData(
        task=task if task is not None else (episode.instruction or ""),
        fps=nominal_fps(float(episode.fps)),
        hands={side: HandArrays(T_world_wrist=np.asarray(playback.T_world_wrist)[sel],
                                q=np.asarray(playback.q_hand)[sel])},  # fmt: skip
        images=images,
        T_world_robotbase=invert_transform(np.asarray(scene.T_robotbase_world)),
        arm_q=np.asarray(playback.arm.q)[sel],
        arm_joint_names=tuple(scene.arm_joint_names),
        tactile=None if tactile is None else np.asarray(tactile)[sel],
        tactile_names=tactile_names,
    )
