"""Headless MuJoCo rendering of any ``mujoco.MjModel`` through a calibrated camera's exact model.

A view is a :class:`robopaint_studio.camera.Camera`: ``T_world_cam`` (4, 4, camera -> model world, OpenCV optical
frame: x right, y down, z forward, metres), ``K`` (3, 3, pixel centres at integers), ``dist`` (OpenCV distortion
coefficients), ``width`` and ``height`` (pixels). ``T_world_cam`` must be expressed in the model's world frame
(compose with the model-from-DF-2-world transform first when they differ).

How: the view is rendered as an ideal pinhole with the same focal lengths on a canvas a little larger than
the image (the scene's OpenGL camera frustum is set from ``K``, so no camera is needed in the model), then
warped with ``cv2.remap`` into the distorted image: each output pixel holds the undistorted (pinhole) pixel
that OpenCV's distortion model sends there. Hence ``geometry.project_points`` of a world point lands on the
pixel where MuJoCo drew it. Outputs:

* rgb: (H, W, 3) uint8, bilinear remap;
* depth: (H, W) float32 metres along the optical axis (camera-frame z, not ray length); pixels that see no
  geometry hold the far-plane distance (``model.vis.map.zfar * model.stat.extent``);
* segmentation: (H, W) int32 geom ids, -1 where no geom (background, or a non-geom decoration);
* drawn: (H, W) bool, a geom covers the pixel (with depth).

``groups`` limits a render to some geom groups (e.g. the robot and the objects, not the table). rgb with
depth and no segmentation costs one draw; segmentation is a second, flat-shaded draw.

``MUJOCO_GL`` defaults to ``egl`` when unset (the package's ``__init__`` sets it before mujoco is imported).
A missing or broken GL backend raises :class:`~.gl_context.RenderBackendError`, which names the backend and what
to install.

One GL context (what a ``mujoco.Renderer`` holds) is kept per canvas size and reused between frames; GL contexts cannot
cross processes, so build a :class:`CameraRenderer` inside each worker.
"""

from __future__ import annotations

# first: with a bad MUJOCO_GL, mujoco's import then raises RenderBackendError (naming what to install)
from .gl_context import RenderTarget

# isort: split
from collections.abc import Collection
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from ..camera import Camera
from ..geometry import project_points
from .camera_maps import CameraMaps, IntrinsicsKey

__all__ = ["CameraRenderer", "ProjectionCheck", "RenderedView", "check_projection", "render_view"]


@dataclass
class RenderedView:
    """One render: any of rgb (H, W, 3) uint8, depth (H, W) float32 metres (camera z), segmentation (H, W)
    int32 geom ids (-1: none), drawn (H, W) bool (a geom covers the pixel; with depth); a field is None when
    it was not requested."""

    rgb: np.ndarray | None = None
    depth: np.ndarray | None = None
    segmentation: np.ndarray | None = None
    drawn: np.ndarray | None = None


class CameraRenderer:
    """Renders an ``MjModel``/``MjData`` pair through calibrated views (exact K, principal point, distortion).

    ``shadows`` / ``reflections`` set the scene's render flags (off by default: they are costly on a CPU GL);
    ``offsamples``: MSAA samples of the colour draw (None: the model's ``visual/quality/offsamples``; 0 halves
    the colour cost on Mesa llvmpipe, for previews); ``max_geom`` bounds the scene's geoms. Canvas sizes
    beyond the model's offscreen framebuffer enlarge ``model.vis.global_.offwidth/offheight`` in place before
    the GL context of that size is made. One GL context per canvas size, kept until :meth:`close`. A render
    costs one draw for rgb (with depth when no segmentation is asked for) and one more for segmentation (with
    depth, read from the same segmentation-mode draw, so ids and depth agree per pixel).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        shadows: bool = False,
        reflections: bool = False,
        offsamples: int | None = None,
        max_geom: int = 10000,
    ) -> None:
        self.model = model
        self.offsamples = offsamples
        self.shadows = shadows
        self.reflections = reflections
        self.max_geom = max_geom
        self._maps: dict[IntrinsicsKey, CameraMaps] = {}
        self._targets: dict[tuple[int, int], RenderTarget] = {}
        self._free = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(model, self._free)

    # ------------------------------------------------------------------------------------------ helpers
    def camera_maps(self, view: Camera) -> CameraMaps:
        """The (cached) :class:`CameraMaps` of ``view``'s intrinsics."""
        key = CameraMaps.key(view)
        cm = self._maps.get(key)
        if cm is None:
            cm = CameraMaps.for_camera(view)
            self._maps[key] = cm
        return cm

    def target(self, size: tuple[int, int]) -> RenderTarget:
        """The GL target of canvas ``size`` = (width, height), made once (raises :class:`RenderBackendError`)."""
        t = self._targets.get(size)
        if t is None:
            vis = self.model.vis.global_
            vis.offwidth = max(int(vis.offwidth), size[0])
            vis.offheight = max(int(vis.offheight), size[1])
            quality = self.model.vis.quality
            saved = int(quality.offsamples)
            if self.offsamples is not None:
                quality.offsamples = int(self.offsamples)  # read when the MjrContext makes its buffers
            try:
                t = RenderTarget(self.model, size, self.max_geom)
            finally:
                quality.offsamples = saved
            t.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
            t.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.reflections
            self._targets[size] = t
        return t

    @property
    def canvas_sizes(self) -> list[tuple[int, int]]:
        """The (width, height) canvas sizes that hold a GL context now (one per size, reused between renders)."""
        return list(self._targets)

    def close(self) -> None:
        """Free every GL context (the renderer stays usable: contexts are remade on demand)."""
        for t in self._targets.values():
            t.close()
        self._targets.clear()

    def __enter__(self) -> CameraRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _update(
        self,
        t: RenderTarget,
        data: mujoco.MjData,
        T_world_cam: np.ndarray,
        cm: CameraMaps,
        groups: Collection[int] | None = None,
    ) -> None:
        """Fill the scene from ``data`` (geom ``groups`` only, None: all), aim its OpenGL camera (both eyes)
        with ``cm``'s pinhole frustum, relight."""
        shown = t.option.geomgroup
        shown[:] = 1 if groups is None else [int(g in groups) for g in range(len(shown))]
        mujoco.mjv_updateScene(self.model, data, t.option, None, self._free, mujoco.mjtCatBit.mjCAT_ALL.value, t.scene)
        T = np.asarray(T_world_cam, dtype=np.float64)
        pos, forward, up = T[:3, 3], T[:3, 2], -T[:3, 1]  # OpenCV (y down, z forward) -> GL (y up, -z forward)
        Wc, Hc = cm.canvas
        K = cm.K_render
        for i in range(2):
            glc = t.scene.camera[i]
            near = float(glc.frustum_near)
            glc.pos[:] = pos
            glc.forward[:] = forward
            glc.up[:] = up
            glc.orthographic = 0
            # Pixel edges at -0.5 and Wc - 0.5 (pixel centres at integers); GL y points up.
            glc.frustum_center = near * ((Wc - 1) / 2 - K[0, 2]) / K[0, 0]
            glc.frustum_width = near * Wc / (2 * K[0, 0])
            glc.frustum_top = near * (K[1, 2] + 0.5) / K[1, 1]
            glc.frustum_bottom = -near * (Hc - 0.5 - K[1, 2]) / K[1, 1]
        mujoco.mjv_makeLights(self.model, data, t.scene)  # the headlight follows the camera just set

    # ------------------------------------------------------------------------------------------ API
    def render(
        self,
        data: mujoco.MjData,
        view: Camera,
        *,
        rgb: bool = True,
        depth: bool = False,
        segmentation: bool = False,
        groups: Collection[int] | None = None,
    ) -> RenderedView:
        """Render ``data`` (kinematics already computed: ``mj_kinematics``/``mj_forward``) through ``view``,
        only the geoms of ``groups`` (None: all)."""
        out = RenderedView()
        if not (rgb or depth or segmentation):
            return out
        cm = self.camera_maps(view)
        t = self.target(cm.canvas)
        map1, map2, mapx, mapy = cm.maps()
        Wc, Hc = cm.canvas
        self._update(t, data, view.T_world_cam, cm, groups)
        raw = np.empty((Hc, Wc), dtype=np.float32) if depth else None
        if rgb:
            buf = np.empty((Hc, Wc, 3), dtype=np.uint8)
            t.draw(segment=False, rgb=buf, depth=None if segmentation else raw)
            out.rgb = cv2.remap(buf[::-1], map1, map2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if segmentation or (depth and not rgb):
            ids = np.empty((Hc, Wc, 3), dtype=np.uint8) if segmentation else None
            t.draw(segment=True, rgb=ids, depth=raw)
            if ids is not None:
                seg = t.segment_ids(ids[::-1]).astype(np.float32)  # ids < 2**24: exact in float32
                out.segmentation = cv2.remap(
                    seg, mapx, mapy, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=-1.0
                ).astype(np.int32)
        if raw is not None:
            ideal = raw[::-1]
            out.depth = cv2.remap(t.linear_depth(ideal), mapx, mapy, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
            hit = (ideal > 0).view(np.uint8)  # the depth map is zero-far: 0 where nothing was drawn
            out.drawn = cv2.remap(hit, mapx, mapy, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT).view(bool)
        return out


def render_view(
    renderer: CameraRenderer,
    data: mujoco.MjData,
    view: Camera,
    *,
    rgb: bool = True,
    depth: bool = False,
    segmentation: bool = False,
) -> RenderedView:
    """:meth:`CameraRenderer.render` as a function (see the module docstring for shapes and units)."""
    return renderer.render(data, view, rgb=rgb, depth=depth, segmentation=segmentation)


@dataclass
class ProjectionCheck:
    """Where MuJoCo drew a small geom vs where the camera model projects its centre (pixels, metres).

    ``uv_render``: (2,) centroid of the geom's segmentation pixels (NaN when not visible); ``uv_project``: (2,)
    ``geometry.project_points`` of ``point_world``; ``depth_render``: rendered depth at the rounded projected
    pixel; ``z_project``: the point's camera-frame z; ``n_pixels``: how many pixels the geom covers.
    """

    uv_render: np.ndarray
    uv_project: np.ndarray
    depth_render: float
    z_project: float
    n_pixels: int

    @property
    def pixel_error(self) -> float:
        return float(np.linalg.norm(self.uv_render - self.uv_project))


def check_projection(
    renderer: CameraRenderer, data: mujoco.MjData, view: Camera, geom_id: int, point_world: np.ndarray
) -> ProjectionCheck:
    """Render ``view`` and compare geom ``geom_id`` (a small sphere, e.g. a fingertip marker, centred on
    ``point_world`` (3,) in the model's world frame, metres) with its projection by the camera model."""
    out = renderer.render(data, view, rgb=False, depth=True, segmentation=True)
    assert out.segmentation is not None and out.depth is not None
    uv, z = project_points(
        np.asarray(point_world, dtype=np.float64)[None], T_world_cam=view.T_world_cam, K=view.K, dist=view.dist
    )
    vs, us = np.nonzero(out.segmentation == geom_id)
    uv_r = np.array([us.mean(), vs.mean()]) if us.size else np.full(2, np.nan)
    depth = float("nan")
    if np.isfinite(uv).all():
        u0, v0 = np.round(uv[0]).astype(int)
        if 0 <= u0 < view.width and 0 <= v0 < view.height:
            depth = float(out.depth[v0, u0])
    return ProjectionCheck(
        uv_render=uv_r, uv_project=uv[0], depth_render=depth, z_project=float(z[0]), n_pixels=int(us.size)
    )
