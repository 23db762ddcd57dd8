"""Backgrounds to paint rendered robots over: clean plates of calibrated cameras, and RGB-D re-projections for
novel views (a room's 3D Gaussian Splatting render: :mod:`.splat_plate`).

Clean plate: the per-pixel temporal median of ``n`` frames sampled evenly across a video stream, decoded
downscaled to the preview width (``VideoStream.frame(k, max_width=...)``), so memory stays at ``n`` preview
frames: the demonstrator's hand and arm, which move, vanish; the static scene stays. Plates of an episode's
camera are cached as PNG in the user cache (``paths.cache_dir("clean_plates")``, written atomically).

Novel (virtual) views: :func:`static_rgbd` takes the median colour and median valid depth of an RGB-D camera
over frames (the static scene as a coloured point cloud, in the colour camera's frame), and
:func:`rgbd_background` re-projects it into another calibrated view with a z-buffer and fills holes.
Images are (H, W, 3) uint8 RGB; depth (H, W) float32 metres along the optical axis, 0 or NaN = unknown in
inputs, ``inf`` = unknown in outputs. ``T_world_cam`` maps camera coordinates to world (OpenCV optical frame).
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from ..atomic import atomic_open
from ..camera import Camera
from ..geometry import project_points, transform_points
from ..paths import cache_dir

if TYPE_CHECKING:
    from ..episode import Episode
    from ..overlay.overlay_models import OverlayModels
    from ..video.stream import VideoStream

__all__ = [
    "clean_plate",
    "clean_plate_from_stream",
    "hand_mask",
    "masked_temporal_median",
    "sample_indices",
    "rgbd_background",
    "static_rgbd",
    "temporal_median",
]

#: Cache format version (bump when the plate computation changes).
_PLATE_VERSION = 2


def sample_indices(n_total: int, n: int) -> np.ndarray:
    """(min(n, n_total),) int64 frame numbers spread evenly over ``0..n_total-1`` (ends included)."""
    if n_total <= 0:
        return np.zeros(0, dtype=np.int64)
    return np.unique(np.round(np.linspace(0, n_total - 1, max(1, min(n, n_total)))).astype(np.int64))


def temporal_median(frames: Iterable[np.ndarray]) -> np.ndarray:
    """Per-pixel median of equally shaped uint8 images (each (H, W) or (H, W, C)); same shape and dtype."""
    stack = np.stack([np.asarray(f) for f in frames])
    if stack.shape[0] == 0:
        raise ValueError("expected at least one frame for a median")
    # Lower median of an even count: stays an input value (no rounding), partition is O(n) per pixel.
    k = (stack.shape[0] - 1) // 2
    return np.partition(stack, k, axis=0)[k].astype(stack.dtype)


def masked_temporal_median(frames: Sequence[np.ndarray], masks: Sequence[np.ndarray]) -> np.ndarray:
    """Per-pixel median of (H, W, 3) uint8 ``frames`` ignoring pixels where the (H, W) bool ``masks`` are set
    (e.g. the demonstrator's projected hand). Pixels masked in every frame were never seen: they are inpainted
    from their surroundings (``cv2.inpaint``), so what was masked never shows through."""
    stack = np.stack([np.asarray(f) for f in frames]).astype(np.float32)
    m = np.stack([np.asarray(k, dtype=bool) for k in masks])
    stack[m] = np.nan
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN pixels
        med = np.nanmedian(stack, axis=0)
    unseen = np.asarray(~np.isfinite(med).all(axis=-1))  # (H, W) bool; asarray: an array to the type checker
    out: np.ndarray = np.clip(np.round(np.nan_to_num(med)), 0, 255).astype(np.uint8)
    if unseen.any():
        out = cv2.inpaint(out, unseen.astype(np.uint8), 5, cv2.INPAINT_TELEA)
    return out


def clean_plate_from_stream(
    video: VideoStream,
    *,
    n: int = 21,
    max_width: int | None = 640,
    frames: np.ndarray | None = None,
    mask_fn: Callable[[int, tuple[int, int]], np.ndarray] | None = None,
) -> np.ndarray:
    """(h, w, 3) uint8 median of ``n`` evenly spread frames of ``video`` (or of ``frames``, frame numbers),
    each decoded at most ``max_width`` wide (None: full size). ``mask_fn(k, (h, w))`` -> (h, w) bool marks
    pixels of stream frame ``k`` to leave out (something that moves but lingers, like a forearm)."""
    ks = sample_indices(video.num_frames, n) if frames is None else np.asarray(frames, dtype=np.int64)
    # Decode in increasing order: a long-GOP stream then continues one decoder instead of seeking per frame.
    imgs = [np.array(video.frame(int(k), max_width=max_width)) for k in np.sort(ks)]
    if mask_fn is None:
        return temporal_median(imgs)
    masks = [mask_fn(int(k), img.shape[:2]) for k, img in zip(np.sort(ks), imgs, strict=True)]
    return masked_temporal_median(imgs, masks)


def _plate_path(episode: Episode, camera: str, n: int, max_width: int | None, mask_hands: bool) -> Path:
    p = Path(episode.path).resolve()
    st = p.stat()
    key = f"v{_PLATE_VERSION}:{p}:{st.st_size}:{st.st_mtime_ns}:{camera}:{n}:{max_width}:{mask_hands}"
    digest = hashlib.sha1(key.encode()).hexdigest()[:16]
    safe = camera.replace("/", "_")
    return cache_dir("clean_plates") / f"{episode.stem}_{safe}_{digest}.png"


#: clean plates are made (and cached) at least this wide, so that one plate serves every smaller size: the
#: workstation's preview, an export at 224 px, a render (decoding costs the same at any output width)
PLATE_WIDTH = 640


def clean_plate(
    episode: Episode,
    camera: str,
    *,
    n: int = 21,
    max_width: int | None = 640,
    cache: bool = True,
    mask_hands: bool = True,
) -> np.ndarray:
    """Clean plate (h, w, 3) uint8 RGB of an episode's calibrated ``camera`` at most ``max_width`` wide (None:
    the stream's size).

    Frames are sampled over the observation frames (through the camera's alignment, so the lead/tail of a
    stream that runs longer is skipped). Made at ``max(max_width, PLATE_WIDTH)`` and cached per episode file
    (path, size, mtime), camera, ``n`` and that width; smaller sizes are resized from it (``INTER_AREA``).
    The plate's pixel scale is ``plate.shape[1] / camera.width`` of the calibration. ``mask_hands``: leave out
    each frame's projected hands and forearms (:func:`hand_mask`, from the glove tracking), which a plain
    median keeps wherever they linger for over half the episode.
    """
    made = None if max_width is None else max(int(max_width), PLATE_WIDTH)
    plate = _clean_plate_at(episode, camera, n=n, max_width=made, cache=cache, mask_hands=mask_hands)
    if max_width is not None and plate.shape[1] > max_width:
        h = max(1, round(plate.shape[0] * max_width / plate.shape[1]))
        plate = cv2.resize(plate, (int(max_width), h), interpolation=cv2.INTER_AREA)
    return plate


def _clean_plate_at(
    episode: Episode, camera: str, *, n: int, max_width: int | None, cache: bool, mask_hands: bool
) -> np.ndarray:
    path = _plate_path(episode, camera, n, max_width, mask_hands) if cache else None
    if path is not None and path.exists():
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is not None:
            return np.ascontiguousarray(img[..., ::-1])
    cam = episode.camera(camera)
    video = cam.video()
    try:
        obs_frames = np.asarray(cam.alignment().frame, dtype=np.int64)
        picks = obs_frames[sample_indices(obs_frames.size, n)]
        picks = np.unique(np.clip(picks, 0, video.num_frames - 1))
    except Exception:  # no per-stream clock: spread over the whole stream
        obs_frames, picks = None, None
    mask_fn = None
    if mask_hands and episode.hands and obs_frames is not None:
        from ..overlay.overlay_models import OverlayModels as _Models

        models = _Models.for_episode(episode)
        view = cam.camera()

        def mask_fn(k: int, shape: tuple[int, int]) -> np.ndarray:
            obs = int(np.argmin(np.abs(obs_frames - k)))  # the observation frame this stream frame serves
            return hand_mask(episode, obs, view, shape=shape, models=models)

    plate = clean_plate_from_stream(video, n=n, max_width=max_width, frames=picks, mask_fn=mask_fn)
    if path is not None:
        ok, buf = cv2.imencode(".png", plate[..., ::-1])
        if ok:
            with atomic_open(path, "wb") as f:
                f.write(buf.tobytes())
    return plate


def hand_mask(
    episode: Episode,
    frame: int,
    view: Camera,
    *,
    shape: tuple[int, int],
    models: OverlayModels,
    hand_radius_m: float = 0.035,
    forearm_radius_m: float = 0.05,
    forearm_length_m: float = 0.33,
    margin_px: int = 2,
) -> np.ndarray:
    """(h, w) bool: the demonstrator's hands and forearms at observation ``frame`` in an image of ``shape``
    (a scaled copy of ``view``'s calibration), drawn as thick projected segments.

    Hands: the glove skeleton's edges, ``hand_radius_m`` thick. Forearm (not tracked): a segment from the
    glove base along its -x axis (towards the elbow), ``forearm_length_m`` long and ``forearm_radius_m`` thick.
    ``models``: the episode's :class:`~robopaint_studio.overlay.frame_geometry.OverlayModels`.
    """
    from ..overlay.frame_geometry import frame_geometry

    h, w = shape
    scale = w / view.width
    mask = np.zeros((h, w), np.uint8)
    geo = frame_geometry(episode, frame, models=models, correspondence="none")
    for hand in geo.gloves.values():
        segs = [(a, b, hand_radius_m) for a, b in hand.skeleton_segments()]
        T = hand.T_world_base
        base = T[:3, 3]
        segs.append((base, base - forearm_length_m * T[:3, 0], forearm_radius_m))
        for a, b, radius in segs:
            pts = a[None] + np.linspace(0.0, 1.0, 6)[:, None] * (b - a)[None]
            uv, z = project_points(pts, T_world_cam=view.T_world_cam, K=view.K, dist=view.dist)
            ok = np.isfinite(uv).all(axis=1) & (z > 0.05)
            if ok.sum() < 2:
                continue
            px = float(np.median(radius * view.K[0, 0] / z[ok])) * scale
            poly = np.round(uv[ok] * scale).astype(np.int32)
            poly = np.clip(poly, -4 * max(h, w), 4 * max(h, w))
            thick = int(np.clip(2 * px + 2 * margin_px, 1, 4 * max(h, w)))
            cv2.polylines(mask, [poly.reshape(-1, 1, 2)], False, 1, thickness=thick, lineType=cv2.LINE_8)
    return mask.astype(bool)


def static_rgbd(episode: Episode, camera: str, *, n: int = 15) -> tuple[np.ndarray, np.ndarray]:
    """(colour (H, W, 3) uint8, depth (H, W) float32 metres, NaN = unknown) of an RGB-D ``camera``'s static
    scene: medians over ``n`` observation frames, depth at the aligned-depth resolution and colour resized to it.

    Depth zeros (no return) are ignored; a pixel with no valid sample in any frame is NaN.
    """
    cam = episode.camera(camera)
    obs = sample_indices(episode.n_frames, n)
    align = cam.alignment().frame
    video = cam.video()
    depths, colours = [], []
    for k in obs:
        d = episode.aligned_depth(camera, np.array([k]))[0]
        depths.append(np.where(d > 0, d, np.nan).astype(np.float32))
        img = np.array(video.frame(int(np.clip(align[k], 0, video.num_frames - 1))))
        if img.shape[:2] != d.shape:
            img = cv2.resize(img, (d.shape[1], d.shape[0]), interpolation=cv2.INTER_AREA)
        colours.append(img)
    colour = temporal_median(colours)
    depth = np.nanmedian(np.stack(depths), axis=0).astype(np.float32)
    return colour, depth


def _unproject(depth: np.ndarray, view: Camera) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) camera-frame points of the valid pixels of ``depth`` (H, W) and their (N,) flat pixel indices."""
    h, w = depth.shape
    sx, sy = w / view.width, h / view.height  # depth may be a downscaled copy of the calibration size
    valid = np.isfinite(depth) & (depth > 0)
    idx = np.flatnonzero(valid)
    v, u = np.divmod(idx, w)
    uv = np.stack([(u + 0.5) / sx - 0.5, (v + 0.5) / sy - 0.5], axis=1).astype(np.float64)
    norm = cv2.undistortPoints(uv.reshape(-1, 1, 2), view.K, view.dist).reshape(-1, 2)
    z = depth.ravel()[idx].astype(np.float64)
    return np.concatenate([norm * z[:, None], z[:, None]], axis=1), idx


def rgbd_background(
    colour: np.ndarray,
    depth: np.ndarray,
    src: Camera,
    dst: Camera,
    *,
    point_px: int = 1,
    fill_iterations: int = 8,
    inpaint: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Re-project an RGB-D image of ``src`` into the novel view ``dst``.

    ``colour`` (H, W, 3) uint8 and ``depth`` (H, W) float32 metres (camera z; 0/NaN unknown) of ``src``;
    returns (rgb (h, w, 3) uint8, depth (h, w) float32, inf = unknown) at ``dst``'s calibration size.
    Points are drawn on their nearest pixel with a z-buffer (nearest wins), pixels left empty take the nearest
    point landing within ``point_px`` pixels, then holes are
    filled by ``fill_iterations`` nearest-depth dilations and, if ``inpaint``, ``cv2.inpaint`` of what is left.
    """
    if colour.shape[:2] != depth.shape:
        colour = cv2.resize(colour, (depth.shape[1], depth.shape[0]), interpolation=cv2.INTER_AREA)
    p_cam, idx = _unproject(depth, src)
    p_world = transform_points(src.T_world_cam, p_cam)
    uv, z = project_points(p_world, T_world_cam=dst.T_world_cam, K=dst.K, dist=dst.dist)
    rgb_src = colour.reshape(-1, 3)[idx]
    W, H = int(dst.width), int(dst.height)
    ok = np.isfinite(uv).all(axis=1) & (z > 0)
    uv, z, rgb_src = uv[ok], z[ok], rgb_src[ok]
    order = np.argsort(-z, kind="stable")  # far first: nearer points overwrite
    ui = np.round(uv[order, 0]).astype(np.int64)
    vi = np.round(uv[order, 1]).astype(np.int64)
    z, rgb_src = z[order].astype(np.float32), rgb_src[order]
    out_depth = np.full((H, W), np.inf, dtype=np.float32)
    out_rgb = np.zeros((H, W, 3), dtype=np.uint8)
    offsets = [(0, 0)] + [
        (du, dv) for dv in range(-point_px, point_px + 1) for du in range(-point_px, point_px + 1) if du or dv
    ]
    for du, dv in offsets:
        uu, vv = ui + du, vi + dv
        inside = (uu >= 0) & (uu < W) & (vv >= 0) & (vv < H)
        flat = vv[inside] * W + uu[inside]
        zz, cc = z[inside], rgb_src[inside]
        # Fancy assignment keeps the last write: sorted far -> near, the nearest point of each pixel stays.
        # The centre pass writes everything; the widened copies only fill pixels still empty (a min over the
        # neighbourhood would bias every depth towards the camera on sloped surfaces).
        take = np.ones(flat.shape, dtype=bool) if (du, dv) == (0, 0) else np.isinf(out_depth.ravel()[flat])
        out_depth.ravel()[flat[take]] = zz[take]
        out_rgb.reshape(-1, 3)[flat[take]] = cc[take]
    _fill_holes(out_rgb, out_depth, fill_iterations, inpaint)
    return out_rgb, out_depth


def _fill_holes(rgb: np.ndarray, depth: np.ndarray, iterations: int, inpaint: bool) -> None:
    """In place: grow known pixels into unknown ones, then inpaint what is left.

    Holes in a re-projected view are mostly disocclusions (scene behind a nearer object) and gaps between
    re-projected points, so a hole takes the farthest known depth of its 3x3 neighbourhood and the mean colour of
    the neighbours that are on that far side (within 5 % of their own neighbourhood's farthest depth).
    """
    kernel = np.ones((3, 3), np.uint8)
    for _ in range(iterations):
        hole = ~np.isfinite(depth)
        if not hole.any():
            return
        d0 = np.where(hole, 0.0, depth).astype(np.float32)
        far = cv2.dilate(d0, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0.0)
        grown = hole & (far > 0)
        if not grown.any():
            break
        side = ((~hole) & (d0 >= 0.95 * far)).astype(np.float32)
        acc = cv2.boxFilter(rgb.astype(np.float32) * side[..., None], -1, (3, 3), normalize=False)
        cnt = cv2.boxFilter(side, -1, (3, 3), normalize=False)
        ok = grown & (cnt > 0)
        rgb[ok] = np.clip(acc[ok] / cnt[ok, None] + 0.5, 0, 255).astype(np.uint8)
        depth[ok] = far[ok]
    hole = ~np.isfinite(depth)
    if inpaint and hole.any() and (~hole).any():
        rgb[:] = cv2.inpaint(rgb, hole.astype(np.uint8), 3, cv2.INPAINT_TELEA)
