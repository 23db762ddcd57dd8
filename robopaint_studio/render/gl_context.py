"""Headless OpenGL for MuJoCo: one offscreen GL context with its ``MjrContext`` and ``MjvScene`` of a canvas size
(:class:`RenderTarget`, what a ``mujoco.Renderer`` holds), driven directly so that one segmentation-mode draw
yields both depth and geom ids.

``MUJOCO_GL`` defaults to ``egl`` when unset (the package's ``__init__`` sets it before mujoco is imported).
A missing or broken GL backend raises :class:`RenderBackendError`, which names the backend and what to install.
GL contexts cannot cross processes: make them inside each worker.
"""

from __future__ import annotations

import os

from ..errors import RobopaintError


class RenderBackendError(RobopaintError, RuntimeError):
    """No OpenGL backend could be created for headless MuJoCo rendering."""


def backend_message(err: BaseException) -> str:
    """What failed (``MUJOCO_GL`` and the error) and what to install or set instead."""
    backend = os.environ.get("MUJOCO_GL", "")
    return (
        f"cannot create a headless OpenGL context for MuJoCo with MUJOCO_GL={backend!r} "
        f"({type(err).__name__}: {err}). Use MUJOCO_GL=egl (default) with the Mesa EGL/GL packages installed "
        "(Debian/Ubuntu: libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgles2; scripts/install-system-deps.sh "
        "installs them), or MUJOCO_GL=osmesa with libosmesa6, or MUJOCO_GL=glfw with a display."
    )


try:  # an invalid MUJOCO_GL already fails inside ``import mujoco``
    import mujoco
except RuntimeError as _err:  # pragma: no cover - exercised in a subprocess by the tests
    raise RenderBackendError(backend_message(_err)) from _err

import numpy as np  # noqa: E402

__all__ = ["RenderBackendError", "RenderTarget", "backend_message"]


class RenderTarget:
    """One offscreen GL context + ``MjrContext`` + ``MjvScene`` of canvas ``size`` = (width, height) pixels
    (what ``mujoco.Renderer`` holds); raises :class:`RenderBackendError` when no GL context can be made."""

    def __init__(self, model: mujoco.MjModel, size: tuple[int, int], max_geom: int) -> None:
        self.model = model
        self.width, self.height = size
        self.gl = None
        self.ctx = None
        try:
            self.gl = mujoco.GLContext(self.width, self.height)
            self.gl.make_current()
            self.ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        except Exception as err:  # missing libEGL/libOSMesa surface as ImportError, AttributeError, ...
            self.close()
            raise RenderBackendError(backend_message(err)) from err
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self.ctx)
        self.ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self.scene = mujoco.MjvScene(model=model, maxgeom=max_geom)
        self.option = mujoco.MjvOption()
        self.rect = mujoco.MjrRect(0, 0, self.width, self.height)

    def draw(self, *, segment: bool, rgb: np.ndarray | None, depth: np.ndarray | None) -> None:
        """Render the scene (as ids when ``segment``) and read back into (H, W, 3) uint8 / (H, W) float32
        buffers (GL rows: bottom first; depth-buffer values, 0 where nothing was drawn)."""
        flags = self.scene.flags
        saved = flags.copy()
        if segment:
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
            flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        assert self.gl is not None, "RenderTarget drawn after close()"
        try:
            self.gl.make_current()
            mujoco.mjr_render(self.rect, self.scene, self.ctx)
            mujoco.mjr_readPixels(rgb, depth, self.rect, self.ctx)
        finally:
            np.copyto(flags, saved)

    def linear_depth(self, raw: np.ndarray) -> np.ndarray:
        """(H, W) float32 depth-buffer values -> camera z in metres (as ``mujoco.Renderer`` computes it)."""
        extent = self.model.stat.extent
        zfar = np.float32(self.model.vis.map.zfar * extent)
        znear = np.float32(self.model.vis.map.znear * extent)
        c_coef = -(zfar + znear) / (zfar - znear)
        d_coef = -(np.float32(2) * zfar * znear) / (zfar - znear)
        c_coef = np.float32(-0.5) * c_coef - np.float32(0.5)
        d_coef = np.float32(-0.5) * d_coef
        return (d_coef / (raw.astype(np.float64) + c_coef)).astype(np.float32)

    def segment_ids(self, rgb: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 id colours -> (H, W) int32 geom ids (-1: no geom)."""
        seg = rgb[..., 0].astype(np.int64) | (rgb[..., 1].astype(np.int64) << 8) | (rgb[..., 2].astype(np.int64) << 16)
        n = self.scene.ngeom
        lut = np.full(n + 2, -1, dtype=np.int32)  # colour = segid + 1, 0 = background
        geom = int(mujoco.mjtObj.mjOBJ_GEOM)
        for g in self.scene.geoms[:n]:
            if g.segid != -1 and g.objtype == geom:
                lut[g.segid + 1] = g.objid
        return lut[np.clip(seg, 0, n + 1)]

    def close(self) -> None:
        if self.ctx is not None:
            if self.gl is not None:
                self.gl.make_current()
            self.ctx.free()
            self.ctx = None
        if self.gl is not None:
            self.gl.free()
            self.gl = None
