"""Adapter: a robot-replayed episode (:func:`~robopaint_studio.render.episode_video.replay_on_robot` +
:class:`~robopaint_studio.render.preview.Painter`) as :class:`~robopaint_studio.export.lerobot.EpisodeData`.

Frames: ``T_world_robotbase = inv(scene.T_robotbase_world)`` (robot base -> DF-2 world, 4x4, m) goes to the
writer, which expresses the wrist in the base frame. Images are painted lazily (one view after the other, as the
writer consumes them) and resized to ``size`` = (height, width) px with ``cv2.INTER_AREA`` (aspect not kept).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any

import cv2
import mujoco
import numpy as np

from robopaint_studio.geometry import invert_transform

from .features import HandArrays
from .lerobot import EpisodeData

__all__ = ["episode_data_from_playback"]


def nominal_fps(measured: float) -> float:
    """The recording's nominal frame rate: the measured one (frames over clock span, e.g. 29.9983) rounded to
    the whole number within 0.5 %. LeRobot loaders match parquet timestamps ``k / fps`` against the video's
    frame times within 1e-4 s, so both must use the same exact rate (a 30.0002 Hz timeline drifts 0.2 ms
    from a 30 Hz video over 30 s)."""
    whole = round(measured)
    return float(whole) if whole > 0 and abs(measured - whole) <= 0.005 * measured else measured


def _painted(episode: Any, playback: Any, n: int, view: Any, size: tuple[int, int]) -> Iterator[np.ndarray]:
    """The painted frames of one view at ``size``, from a painter of its own, created when the first frame is
    asked for: views are encoded in parallel threads and GL contexts (and the MuJoCo state) must not be
    shared between them. Rendered at the output height (the camera's aspect kept), then resized."""
    from ..render.preview import Painter

    kind = "real" if view.kind in ("rgb", "rgbd") else "virtual"
    h, w = size
    own = dataclasses.replace(
        playback, scene=dataclasses.replace(playback.scene, data=mujoco.MjData(playback.scene.model))
    )
    width = max(w, int(np.ceil(h * view.view.width / view.view.height)))
    painter = Painter(episode, own, max_width=width)
    try:
        for i in range(n):
            f = painter.frame(i, name=view.name, view=view.view, kind=kind)
            if f.shape[:2] != (h, w):
                f = cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA)
            yield np.ascontiguousarray(f)
    finally:
        painter.close()


def episode_data_from_playback(
    episode: Any,
    playback: Any,
    views: list[Any],
    *,
    side: str = "right",
    size: tuple[int, int] = (224, 224),
    tactile: np.ndarray | None = None,
    tactile_names: tuple[str, ...] = (),
    task: str | None = None,
) -> EpisodeData:
    """``episode`` (an open :class:`~robopaint_studio.episode.reader.Episode`), its ``playback``
    (:class:`~robopaint_studio.render.playback.RobotPlayback` of hand ``side``) and the ``views``
    (:class:`~robopaint_studio.render.views.ViewInfo`) to export as ``observation.images.<name>`` (``/`` in a
    name becomes ``_``), each painted by a painter of its own in the thread that encodes it. ``tactile``
    (n, n_pads): per-pad totals, optional."""
    n = playback.n_frames
    scene = playback.scene
    images = {v.name.replace("/", "_"): _painted(episode, playback, n, v, size) for v in views}
    return EpisodeData(
        task=task if task is not None else (episode.instruction or ""),
        fps=nominal_fps(float(episode.fps)),
        hands={side: HandArrays(T_world_wrist=playback.T_world_wrist, q=playback.q_hand)},
        images=images,
        T_world_robotbase=invert_transform(np.asarray(scene.T_robotbase_world)),
        arm_q=np.asarray(playback.arm.q),
        arm_joint_names=tuple(scene.arm_joint_names),
        tactile=tactile,
        tactile_names=tactile_names,
    )
