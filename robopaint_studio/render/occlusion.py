"""How much of the hand and of the objects the arm hides, per view and frame, measured by segmentation.

    report = measure_occlusion(playback, views, stride=3)           # views: Camera list or {name: Camera}
    report.hand_hidden[v, k], report.object_hidden[v, k]           # fraction in [0, 1] (NaN: not in view)
    flag_frames(report, threshold=0.3)                              # observation frames to look at

Per view and frame, two flat geom-id draws of the robot scene through the camera's exact model (K,
distortion; :class:`~robopaint_studio.render.camera.CameraRenderer`), at most ``max_width`` pixels wide:
hand + objects + arm, then hand + objects alone. A pixel of the DexH13 (of an object) in the second that
the arm covers in the first is hidden by the arm. Nothing else occludes: the hand in front of the object it
holds is the demonstration, and the table is not drawn (objects stand on it, the arm base is above it).

Geoms are classed by their body (``arm/``, ``hand/``, ``object/``; see :mod:`.robot`). The links rigid with
the flange (the mount) are not counted as the arm: they move with the hand wherever the base stands, so
no placement changes what they hide. The meter renders a
private copy of the model with its own geom groups, so the scene's model (and anything painting it) is left
alone. Cost: two draws per view and frame, about 5 ms for both at 160 px on a CPU GL (Mesa llvmpipe; the
GL call overhead dominates at that size), so every 3rd frame of a 30 s episode in two views takes about 3 s
(``benchmarks/bench_occlusion.py``).
"""

from __future__ import annotations

import copy
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np

from ..camera import Camera
from .camera import CameraRenderer
from .playback import RobotPlayback
from .robot import ARM_PREFIX, HAND_PREFIX, RobotScene

__all__ = [
    "FrameOcclusion",
    "OcclusionMeter",
    "OcclusionReport",
    "flag_frames",
    "hidden_fractions",
    "measure_occlusion",
    "named_views",
]

#: geom groups of the meter's private model copy: hand and objects, arm; everything else in group 0, not drawn
_TARGET_GROUP, _ARM_GROUP = 1, 2


class FrameOcclusion(NamedTuple):
    """One view at one frame: hidden fractions of the hand's and the objects' pixels (NaN: none in view) and
    how many pixels each covers without the arm."""

    hand_hidden: float
    object_hidden: float
    hand_pixels: int
    object_pixels: int


def hidden_fractions(
    seg_with_arm: np.ndarray,
    seg_without_arm: np.ndarray,
    *,
    arm_ids: Collection[int],
    hand_ids: Collection[int],
    object_ids: Collection[int],
) -> FrameOcclusion:
    """From two (H, W) int geom-id images of one view (-1: no geom), with and without the arm drawn: the
    fraction of hand (object) pixels of ``seg_without_arm`` that are arm pixels in ``seg_with_arm``."""
    a, b = np.asarray(seg_with_arm), np.asarray(seg_without_arm)
    if a.shape != b.shape:
        raise ValueError(f"segmentations differ in shape: {a.shape} vs {b.shape}")
    size = int(max(a.max(initial=-1), b.max(initial=-1), *arm_ids, *hand_ids, *object_ids, 0)) + 2
    label = np.zeros(size, dtype=np.uint8)  # index 0: id -1 (no geom)
    label[np.asarray(list(arm_ids), dtype=np.int64) + 1] = 1
    label[np.asarray(list(hand_ids), dtype=np.int64) + 1] = 2
    label[np.asarray(list(object_ids), dtype=np.int64) + 1] = 3
    arm = label[a + 1] == 1
    out = []
    for cls in (2, 3):
        seen = label[b + 1] == cls
        n = int(seen.sum())
        out.append((float((seen & arm).sum()) / n if n else float("nan"), n))
    return FrameOcclusion(out[0][0], out[1][0], out[0][1], out[1][1])


@dataclass(frozen=True)
class OcclusionReport:
    """Occlusion by the arm over some frames of an episode in some views.

    ``view_names`` (n_views,); ``frames`` (n_frames,) observation frames; ``hand_hidden`` and
    ``object_hidden`` (n_views, n_frames): fraction of the DexH13's (all objects' together) pixels the arm
    hides, NaN where there are none in the view; ``hand_pixels`` / ``object_pixels`` (n_views, n_frames):
    their pixels without the arm, at the measured size (``max_width``)."""

    view_names: tuple[str, ...]
    frames: np.ndarray
    hand_hidden: np.ndarray
    object_hidden: np.ndarray
    hand_pixels: np.ndarray
    object_pixels: np.ndarray
    max_width: int | None

    def worst(self) -> np.ndarray:
        """(n_frames,) the largest hidden fraction, hand or object, over the views (0 where none is seen)."""
        both = np.concatenate([self.hand_hidden, self.object_hidden], axis=0)
        return np.where(np.isnan(both), 0.0, both).max(axis=0, initial=0.0)

    def mean_hidden(self) -> float:
        """The mean over views and frames of the mean of the hand's and the objects' hidden fractions (the
        ones in view); 0 when nothing is ever in view."""
        pair = np.stack([self.hand_hidden, self.object_hidden])
        seen = ~np.isnan(pair)
        per = np.where(seen, pair, 0.0).sum(axis=0) / np.maximum(seen.sum(axis=0), 1)
        any_seen = seen.any(axis=0)
        return float(per[any_seen].mean()) if any_seen.any() else 0.0

    def view(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(hand_hidden, object_hidden), each (n_frames,), of one view."""
        k = self.view_names.index(name)
        return self.hand_hidden[k], self.object_hidden[k]


def flag_frames(
    report: OcclusionReport, threshold: float = 0.3, *, hand: bool = True, objects: bool = True
) -> np.ndarray:
    """(k,) observation frames of ``report`` where, in some view, the arm hides more than ``threshold`` of the
    hand's (``hand``) or the objects' (``objects``) pixels."""
    rows = [r for r, on in ((report.hand_hidden, hand), (report.object_hidden, objects)) if on]
    if not rows:
        return np.zeros(0, dtype=np.int64)
    hidden = np.concatenate(rows, axis=0)
    over = np.where(np.isnan(hidden), False, hidden > threshold).any(axis=0)
    return np.asarray(report.frames, dtype=np.int64)[over]


#: views to measure: cameras (named by their ``name``), ``(name, camera)`` pairs, or ``{name: camera}``
ViewsArg = Sequence[Camera | tuple[str, Camera]] | Mapping[str, Camera]


def named_views(views: ViewsArg) -> list[tuple[str, Camera]]:
    """``(name, camera)`` pairs from ``{name: Camera}``, a sequence of :class:`~robopaint_studio.camera.Camera`
    (each named by its ``name``) or a sequence of such pairs."""
    if isinstance(views, Mapping):
        return [(str(n), v) for n, v in views.items()]
    return [(str(v[0]), v[1]) if isinstance(v, tuple) else (v.name, v) for v in views]


class OcclusionMeter:
    """Measures occlusion by the arm in views of ``model`` posed by any ``MjData`` of a model with the same
    geoms (the robot scene at another base included: only poses differ). ``arm_ids`` / ``hand_ids`` /
    ``object_ids``: geom ids per class. Owns GL contexts: create and use it in one thread, then
    :meth:`close`."""

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        arm_ids: Collection[int],
        hand_ids: Collection[int],
        object_ids: Collection[int],
        max_width: int | None = 160,
    ) -> None:
        self.arm_ids, self.hand_ids, self.object_ids = set(arm_ids), set(hand_ids), set(object_ids)
        self.max_width = max_width
        self.model = copy.deepcopy(model)
        self.model.geom_group[:] = 0
        self.model.geom_group[sorted(self.hand_ids | self.object_ids)] = _TARGET_GROUP
        self.model.geom_group[sorted(self.arm_ids)] = _ARM_GROUP
        # no MSAA: a multisampled id draw would blend neighbouring ids into ids of neither
        self.renderer = CameraRenderer(self.model, offsamples=0)

    @classmethod
    def for_scene(cls, scene: RobotScene, *, max_width: int | None = 160, count_mount: bool = False) -> OcclusionMeter:
        """A meter of a :class:`~robopaint_studio.render.robot.RobotScene`: arm = geoms of ``arm/`` bodies,
        hand = ``hand/`` bodies, objects = the scene's object geoms. The mount (the arm links rigid with the
        flange, e.g. the UR5's ``wrist_3_link``) moves with the hand wherever the base stands, so what it hides
        is left out unless ``count_mount``."""
        m = scene.model
        robot = sorted(scene.segment_ids["robot"])
        body = [m.body(m.geom_bodyid[g]).name for g in robot]
        mount = int(m.body_weldid[m.body(ARM_PREFIX + scene.arm.flange).id])
        moving = [count_mount or int(m.body_weldid[m.geom_bodyid[g]]) != mount for g in robot]
        return cls(
            m,
            arm_ids=[g for g, b, mv in zip(robot, body, moving, strict=True) if b.startswith(ARM_PREFIX) and mv],
            hand_ids=[g for g, b in zip(robot, body, strict=True) if b.startswith(HAND_PREFIX)],
            object_ids=scene.segment_ids["object"],
            max_width=max_width,
        )

    def measure(self, data: mujoco.MjData, view: Camera) -> FrameOcclusion:
        """One view of ``data`` (kinematics computed)."""
        v = view.scaled(self.max_width)
        both = self.renderer.render(data, v, rgb=False, segmentation=True, groups=(_TARGET_GROUP, _ARM_GROUP))
        alone = self.renderer.render(data, v, rgb=False, segmentation=True, groups=(_TARGET_GROUP,))
        assert both.segmentation is not None and alone.segmentation is not None
        return hidden_fractions(
            both.segmentation, alone.segmentation,
            arm_ids=self.arm_ids, hand_ids=self.hand_ids, object_ids=self.object_ids,
        )  # fmt: skip

    def report(
        self, playback: RobotPlayback, views: ViewsArg, frames: Iterable[int], *, frame_ids: Iterable[int] | None = None
    ) -> OcclusionReport:
        """Occlusion at ``frames`` of ``playback`` (posed on its own ``MjData``, so the caller's is untouched)
        in ``views``. ``frame_ids``: the observation frames to report them as (default ``frames``; for a
        playback of a subset of an episode's frames)."""
        named = named_views(views)
        idx = np.asarray(list(frames), dtype=np.int64)
        ids = idx if frame_ids is None else np.asarray(list(frame_ids), dtype=np.int64)
        if len(ids) != len(idx):
            raise ValueError(f"{len(idx)} frames but {len(ids)} frame ids")
        own = playback.with_own_data()
        shape = (len(named), len(idx))
        hand, obj = np.full(shape, np.nan), np.full(shape, np.nan)
        hand_px, obj_px = np.zeros(shape, dtype=np.int64), np.zeros(shape, dtype=np.int64)
        for k, i in enumerate(idx):
            own.set_frame(int(i))
            for v, (_, view) in enumerate(named):
                hand[v, k], obj[v, k], hand_px[v, k], obj_px[v, k] = self.measure(own.scene.data, view)
        return OcclusionReport(tuple(n for n, _ in named), ids, hand, obj, hand_px, obj_px, self.max_width)

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> OcclusionMeter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def measure_occlusion(
    playback: RobotPlayback,
    views: ViewsArg,
    *,
    frames: Iterable[int] | None = None,
    stride: int = 1,
    max_width: int | None = 160,
    count_mount: bool = False,
) -> OcclusionReport:
    """Occlusion by the arm of ``playback`` in ``views`` at ``frames`` (default: every ``stride``-th frame),
    rendered at most ``max_width`` pixels wide (``count_mount``: see :meth:`OcclusionMeter.for_scene`). Two
    draws per view and frame (see the module docstring)."""
    idx = range(0, playback.n_frames, max(1, int(stride))) if frames is None else frames
    with OcclusionMeter.for_scene(playback.scene, max_width=max_width, count_mount=count_mount) as meter:
        return meter.report(playback, views, idx)
