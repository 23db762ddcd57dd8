"""The colour the episode's cameras see on objects whose mesh file carries none (CAD exports, bare scans).

    rgb = object_colours_from_cameras(episode, scene, ["bottle"], T_world_objects, objects_valid)

At the valid frame where the demonstrator's hands are farthest from the object, it renders the object in each
colour camera with the robot scene's own lighting, takes the median colour of the pixels it covers in that
camera's video frame (less the projected hands, :func:`~.background.hand_mask`) and divides by the median
shading of a white object there, so that the object painted in that colour looks as the cameras see it.
Results are cached per episode file and object (``paths.cache_dir("object_colours")``).

Colours are RGB in 0..1; images (H, W, 3) uint8 RGB; ``T_world_*`` (4, 4) map their frame to the DF-2 world.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import cv2
import mujoco
import numpy as np

from ..atomic import atomic_open
from ..episode import Episode
from ..overlay.compose import aligned_video_frame
from ..overlay.overlay_models import OverlayModels
from ..paths import cache_dir
from ..video.errors import VideoError
from .background import hand_mask
from .camera import CameraRenderer
from .gl_context import RenderBackendError
from .robot import GEOM_GROUPS, RobotScene

__all__ = ["object_colours_from_cameras"]

#: Cache format version (bump when the sampling changes).
_COLOUR_VERSION = 1


def object_colours_from_cameras(
    episode: Episode,
    scene: RobotScene,
    names: Sequence[str],
    T_world_objects: Mapping[str, np.ndarray],
    objects_valid: Mapping[str, np.ndarray],
    *,
    max_width: int = 320,
    min_pixels: int = 12,
    cache: bool = True,
) -> dict[str, np.ndarray]:
    """``{name: (3,) float RGB in 0..1}``: the colour to give each object of ``names`` (objects of ``scene``)
    so that, rendered in ``scene``, it looks as the episode's colour cameras see it; objects no camera sees
    (at least ``min_pixels`` clear pixels) are left out. ``T_world_objects``: {name: (n, 4, 4)} poses per
    observation frame, ``objects_valid``: {name: (n,) bool}. Frames are decoded at most ``max_width`` wide."""
    out: dict[str, np.ndarray] = {}
    todo = []
    for name in names:
        path = _colour_path(episode, scene, name) if cache else None
        if path is not None and path.exists():
            try:
                rgb = json.loads(path.read_text())["rgb"]
            except (OSError, ValueError, KeyError):
                rgb = False  # unreadable: sample again
            if rgb is not False:
                if rgb is not None:
                    out[name] = np.asarray(rgb, dtype=np.float64)
                continue
        todo.append((name, path))
    if not todo:
        return out
    try:
        sampler = _ColourSampler(episode, scene, T_world_objects, objects_valid, max_width, min_pixels)
    except RenderBackendError as err:
        # colour is cosmetic: a replay without GL (arm IK, 3D views) must not fail for it
        warnings.warn(f"objects keep their default colour: {err}", RuntimeWarning, stacklevel=2)
        return out
    try:
        for name, path in todo:
            rgb = sampler.colour(name)
            if rgb is not None:
                out[name] = rgb
            if path is not None:
                with atomic_open(path, "w") as f:
                    f.write(json.dumps({"rgb": None if rgb is None else [float(c) for c in rgb]}))
    finally:
        sampler.close()
    return out


def _colour_path(episode: Episode, scene: RobotScene, name: str) -> Path:
    p = Path(episode.path).resolve()
    st = p.stat()
    mesh = scene.object_mesh_files.get(name)
    mesh_id = f"{mesh}:{mesh.stat().st_mtime_ns}" if mesh is not None and mesh.exists() else str(mesh)
    key = f"v{_COLOUR_VERSION}:{p}:{st.st_size}:{st.st_mtime_ns}:{episode.extrinsics_convention}:{name}:{mesh_id}"
    digest = hashlib.sha1(key.encode()).hexdigest()[:16]
    return cache_dir("object_colours") / f"{episode.stem}_{name.replace('/', '_')}_{digest}.json"


class _ColourSampler:
    """Renders the scene's objects (white, on a copy of its model: the scene itself may be drawing elsewhere)
    through each colour camera and reads the camera's frame under them."""

    def __init__(
        self,
        episode: Episode,
        scene: RobotScene,
        T_world_objects: Mapping[str, np.ndarray],
        objects_valid: Mapping[str, np.ndarray],
        max_width: int,
        min_pixels: int,
    ) -> None:
        self.episode, self.poses, self.valid = episode, T_world_objects, objects_valid
        self.max_width, self.min_pixels = max_width, min_pixels
        model = copy.copy(scene.model)
        ids = sorted(set().union(*scene.object_geom_ids.values())) if scene.object_geom_ids else []
        model.geom_rgba[ids] = 1.0  # white: the render's colour is the scene's shading alone
        model.geom_matid[ids] = -1
        self.scene = dataclasses.replace(scene, model=model, data=mujoco.MjData(model))
        self.group = GEOM_GROUPS["object"]
        self.renderer = CameraRenderer(model)
        self.cameras = [c for c in episode.cameras if c.has_video and (c.kind == "rgb" or c.name.endswith("/color"))]
        self._models: OverlayModels | None = None

    def close(self) -> None:
        self.renderer.close()

    def _frame(self, name: str) -> int | None:
        """The valid frame of ``name`` where the nearest glove wrist is farthest from it (least occluded)."""
        valid = np.flatnonzero(np.asarray(self.valid[name], dtype=bool))
        if valid.size == 0:
            return None
        pos = np.asarray(self.poses[name], dtype=np.float64)[valid, :3, 3]
        dist = np.full(valid.size, np.inf)
        for hand in self.episode.hands.values():
            wrist = hand.T_world_wrist(slice(None))[valid, :3, 3]
            # an untracked wrist may be anywhere: count it as touching the object
            dist = np.minimum(dist, np.nan_to_num(np.linalg.norm(wrist - pos, axis=1), nan=0.0))
        return int(valid[int(np.argmax(dist))])

    def colour(self, name: str) -> np.ndarray | None:
        i = self._frame(name)
        if i is None:
            return None
        poses = {n: T[i] for n, T in self.poses.items() if self.valid[n][i]}
        model = self.scene.model
        for n, geoms in self.scene.object_geom_ids.items():
            # objects without a pose at frame i are not drawn (they would hide the object from where they were)
            model.geom_group[sorted(geoms)] = self.group if n in poses else 5
        self.scene.set_state(T_world_objects=poses)
        ids = np.array(sorted(self.scene.object_geom_ids[name]), dtype=np.int32)
        albedos, weights = [], []
        for cam in self.cameras:
            full = cam.camera()
            view = full.scaled(self.max_width)
            r = self.renderer.render(self.scene.data, view, rgb=True, segmentation=True, groups=(self.group,))
            assert r.rgb is not None and r.segmentation is not None
            # eroded: edge pixels mix with the background, and calibration is never exact to the pixel
            mask = cv2.erode(np.isin(r.segmentation, ids).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
            if mask.sum() < self.min_pixels:
                continue
            if self.episode.hands:
                if self._models is None:
                    self._models = OverlayModels.for_episode(self.episode)
                mask &= ~hand_mask(self.episode, i, full, shape=mask.shape, models=self._models)
                if mask.sum() < self.min_pixels:
                    continue
            try:
                video = cam.video()
                k = min(aligned_video_frame(cam, i), video.num_frames - 1)
                image = np.asarray(video.frame(k, max_width=view.width))
            except VideoError:
                continue  # a corrupt stream (inspect reports it): the other cameras still see the object
            if image.shape[:2] != mask.shape:
                image = cv2.resize(image, (mask.shape[1], mask.shape[0]), interpolation=cv2.INTER_AREA)
            seen = np.median(image[mask].astype(np.float64), axis=0)
            shade = np.maximum(np.median(r.rgb[mask].astype(np.float64), axis=0), 1.0)
            albedos.append(seen / shade)
            weights.append(float(mask.sum()))
        if not albedos:
            return None
        rgb = _weighted_median(np.array(albedos), np.array(weights))
        # brighter than a white object can be drawn: keep the hue, as bright as the scene can paint it
        return rgb / max(1.0, float(rgb.max()))


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(C,) per-column median of ``values`` (n, C) weighted by ``weights`` (n,)."""
    out = np.empty(values.shape[1])
    for c in range(values.shape[1]):
        order = np.argsort(values[:, c])
        cum = np.cumsum(weights[order])
        out[c] = values[order[np.searchsorted(cum, cum[-1] / 2)], c]
    return out
