"""Painting: composite rendered robot and object pixels over a background (clean plate, RGB-D re-projection or
3DGS render).

``paint(background, rgb, mask)`` replaces the background where ``mask`` is set, with a feathered (anti-aliased)
edge. The mask comes from a segmentation (``paint_mask(seg, classes)``: the painted geom ids) or from a render of
only the painted geom groups (its ``drawn`` pixels), optionally less what a known background depth hides
(:func:`occluded`: a real surface nearer than the rendered one). Everything else keeps the background's exact
pixels, so for a calibrated camera the demonstrator's hand, absent from the clean plate, never appears.

Swaps: a background swap is just another background; :func:`set_geom_appearance` changes geoms' colour or
material in the model before rendering (object colour / texture swap) and returns what it replaced so that
:func:`restore_geom_appearance` can put it back. :func:`geom_ids_of_bodies` lists the geoms of body subtrees
(the robot, an object) to pass as ``classes``.

Images are (H, W, 3) uint8 RGB; depths (H, W) float32 metres along the optical axis (background depth:
0, NaN or inf = unknown); segmentation (H, W) int32 geom ids (-1: none).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco's first import picks a GL backend (see .camera)

import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

__all__ = [
    "GeomAppearance",
    "geom_ids_of_bodies",
    "occluded",
    "paint",
    "paint_mask",
    "restore_geom_appearance",
    "set_geom_appearance",
]


def occluded(
    render_depth: np.ndarray, background_depth: np.ndarray, *, occlusion_margin_m: float = 0.01
) -> np.ndarray:
    """(H, W) bool: rendered pixels behind a known ``background_depth`` (resized to the render's size with
    nearest neighbours if needed; 0, NaN or inf = unknown) by more than ``occlusion_margin_m`` metres."""
    H, W = render_depth.shape
    bg: np.ndarray = np.asarray(background_depth, dtype=np.float32)
    if bg.shape != (H, W):
        bg = cv2.resize(bg, (W, H), interpolation=cv2.INTER_NEAREST)
    return np.isfinite(bg) & (bg > 0) & (render_depth > bg + occlusion_margin_m)


def paint_mask(
    seg: np.ndarray,
    classes: Iterable[int] | np.ndarray,
    *,
    render_depth: np.ndarray | None = None,
    background_depth: np.ndarray | None = None,
    occlusion_margin_m: float = 0.01,
) -> np.ndarray:
    """(H, W) bool: pixels whose geom id is in ``classes`` and, where ``background_depth`` is known, not behind
    the real scene by more than ``occlusion_margin_m`` metres (:func:`occluded`)."""
    ids = np.asarray(list(classes) if not isinstance(classes, np.ndarray) else classes, dtype=np.int32).ravel()
    if ids.size == 0:
        return np.zeros(seg.shape, dtype=bool)
    lut_size = int(max(ids.max(), seg.max(initial=-1))) + 2
    lut = np.zeros(lut_size, dtype=bool)
    lut[ids + 1] = True  # index 0 = id -1 (background)
    mask = lut[np.clip(seg, -1, lut_size - 2) + 1]
    if background_depth is not None and render_depth is not None:
        mask &= ~occluded(render_depth, background_depth, occlusion_margin_m=occlusion_margin_m)
    return mask


def paint(background: np.ndarray, render_rgb: np.ndarray, mask: np.ndarray, *, feather_px: float = 1.0) -> np.ndarray:
    """(H, W, 3) uint8: ``render_rgb`` over ``background`` where ``mask`` (H, W) bool is set (from
    :func:`paint_mask`, or a render's ``drawn`` pixels).

    ``feather_px``: the mask edge is blended over about that many pixels on each side (0: hard edge). Pixels
    farther than ``ceil(feather_px)`` from the mask are the background's, bit for bit. ``background`` may be a
    plate at another size: it is resized to the render's size first.
    """
    H, W = mask.shape
    bg = np.asarray(background)
    if bg.shape[:2] != (H, W):
        bg = cv2.resize(bg, (W, H), interpolation=cv2.INTER_AREA if bg.shape[1] > W else cv2.INTER_LINEAR)
    out = bg.copy()
    if not mask.any():
        return out
    if feather_px <= 0:
        out[mask] = render_rgb[mask]
        return out
    # Work on the mask's bounding box (grown by the feather): the robot is usually a fraction of the frame.
    r = int(np.ceil(feather_px))
    vs, us = np.nonzero(mask.any(axis=1))[0], np.nonzero(mask.any(axis=0))[0]
    v0, v1 = max(0, vs[0] - r), min(H, vs[-1] + r + 1)
    u0, u1 = max(0, us[0] - r), min(W, us[-1] + r + 1)
    m = mask[v0:v1, u0:u1].astype(np.float32)
    k = 2 * r + 1
    sigma = max(feather_px, 1e-3) / 2

    def blur(a: np.ndarray) -> np.ndarray:
        return cv2.GaussianBlur(a, (k, k), sigmaX=sigma, borderType=cv2.BORDER_REPLICATE)

    alpha = blur(m)
    f = render_rgb[v0:v1, u0:u1].astype(np.float32)
    # Just outside the mask the render shows its own backdrop: extend the painted colour there instead
    # (mask-weighted mean of the neighbours), so the feather blends robot into background, not into the backdrop.
    ext = blur(f * m[..., None]) / np.maximum(alpha, 1e-6)[..., None]
    f = np.where(m[..., None] > 0, f, ext)
    b = bg[v0:v1, u0:u1].astype(np.float32)
    out[v0:v1, u0:u1] = np.clip(b + alpha[..., None] * (f - b) + 0.5, 0, 255).astype(np.uint8)
    return out


# ---------------------------------------------------------------------------------------------------------------
# Model edits: which geoms to paint, and appearance swaps


def geom_ids_of_bodies(model: mujoco.MjModel, bodies: Sequence[str | int]) -> np.ndarray:
    """(k,) int32 ids of every geom on the given bodies and their descendants (names or ids)."""
    roots = {model.body(b).id if isinstance(b, str) else int(b) for b in bodies}
    in_tree = np.zeros(model.nbody, dtype=bool)
    for i in range(model.nbody):  # parents precede children in MuJoCo's body order
        in_tree[i] = i in roots or (i > 0 and in_tree[model.body_parentid[i]])
    return np.flatnonzero(in_tree[model.geom_bodyid]).astype(np.int32)


@dataclass
class GeomAppearance:
    """Saved ``geom_rgba`` (k, 4) and ``geom_matid`` (k,) of geoms ``ids`` (k,), for restoring."""

    ids: np.ndarray
    rgba: np.ndarray
    matid: np.ndarray


def set_geom_appearance(
    model: mujoco.MjModel,
    ids: Iterable[int] | np.ndarray,
    *,
    rgba: Sequence[float] | np.ndarray | None = None,
    material: str | int | None = None,
) -> GeomAppearance:
    """Recolour (``rgba``, drops the material so the colour shows) or re-material (``material`` name/id, e.g. a
    textured one) geoms ``ids`` in place; returns the previous appearance for :func:`restore_geom_appearance`."""
    ids = np.asarray(list(ids) if not isinstance(ids, np.ndarray) else ids, dtype=np.int64).ravel()
    saved = GeomAppearance(ids=ids.copy(), rgba=model.geom_rgba[ids].copy(), matid=model.geom_matid[ids].copy())
    if material is not None:
        mid = model.material(material).id if isinstance(material, str) else int(material)
        model.geom_matid[ids] = mid
    if rgba is not None:
        model.geom_rgba[ids] = np.asarray(rgba, dtype=np.float32)
        if material is None:
            model.geom_matid[ids] = -1
    return saved


def restore_geom_appearance(model: mujoco.MjModel, saved: GeomAppearance) -> None:
    """Undo :func:`set_geom_appearance`."""
    model.geom_rgba[saved.ids] = saved.rgba
    model.geom_matid[saved.ids] = saved.matid
