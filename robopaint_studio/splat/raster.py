"""Rendering a splat for any :class:`~robopaint_studio.camera.Camera` on the CPU: colour, coverage and depth for
the camera's exact K, size and distortion.

The pipeline (3D Gaussian Splatting's, on one core): project and cull (:mod:`.projection`), bin into 16 x 16 tiles
and composite front to back (:mod:`.tiles`), then, for a camera with distortion, warp the pinhole render onto it
(:mod:`.distortion`). The splat must be in the world frame (see :func:`~.align.transform_splat`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robopaint_studio.camera import Camera

from .distortion import distortion_warp, warp_image
from .errors import SplatError
from .gaussians import GaussianSplat
from .projection import MIN_ALPHA, project_gaussians
from .tiles import TILE, bin_to_tiles, composite_tiles

__all__ = ["SplatImage", "render_splat"]


@dataclass(frozen=True, eq=False, kw_only=True)
class SplatImage:
    """One render. Pixel (row y, column x) is centred at image coordinates (x, y)."""

    #: (H, W, 3) float32 RGB composited over the background; >= 0, not clipped above (the splat's SH colours
    #: may exceed 1: clip for display, as :meth:`rgb_uint8` does)
    rgb: np.ndarray
    #: (H, W) float32 coverage in [0, 1]: 1 - the transmittance left after the last Gaussian
    alpha: np.ndarray
    #: (H, W) float32 metres along the camera's z (optical axis): the alpha-weighted mean of the camera z of the
    #: Gaussians' centres, sum(T_i alpha_i z_i) / sum(T_i alpha_i), i.e. normalised by the coverage (an opaque
    #: surface's depth even at a soft edge); +inf where no Gaussian covers the pixel (alpha 0)
    depth: np.ndarray

    def rgb_uint8(self) -> np.ndarray:
        """(H, W, 3) uint8, colour clipped to [0, 1] and rounded."""
        return np.round(np.clip(self.rgb, 0.0, 1.0) * 255.0).astype(np.uint8)


def _render_pinhole(
    splat: GaussianSplat, camera: Camera, background: np.ndarray, near: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    screen = project_gaussians(splat, camera=camera, near=near)
    width, height = camera.width, camera.height
    tiles_x, tiles_y = -(-width // TILE), -(-height // TILE)
    starts, members = bin_to_tiles(screen.boxes, tiles_x, tiles_y, TILE)
    rgb = np.zeros((height, width, 3))
    transmittance = np.ones((height, width))
    depth_sum = np.zeros((height, width))
    composite_tiles(
        starts, members, screen.means, screen.conics, screen.opacities, screen.colors, screen.depths,
        screen.boxes, width, height, TILE, MIN_ALPHA, rgb, transmittance, depth_sum,
    )  # fmt: skip
    coverage = 1.0 - transmittance
    rgb += transmittance[:, :, None] * background
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(coverage > 0.0, depth_sum / coverage, np.inf)
    return rgb.astype(np.float32), coverage.astype(np.float32), depth.astype(np.float32)


def render_splat(
    splat: GaussianSplat,
    *,
    camera: Camera,
    background: tuple[float, float, float] = (0.0, 0.0, 0.0),
    near: float = 0.01,
) -> SplatImage:
    """``splat`` (world frame) seen by ``camera``: its K, its size, its distortion (a pinhole render on a larger
    canvas warped by OpenCV maps; see :mod:`.distortion`). ``background``: RGB in [0, 1] behind the splat (and
    outside the canvas); ``near``: metres, Gaussians closer to the camera plane are skipped."""
    if camera.width < 1 or camera.height < 1:
        raise SplatError(f"camera {camera.name}: cannot render a {camera.width} x {camera.height} image")
    bg = np.asarray(background, dtype=np.float64).reshape(3)
    if not camera.has_distortion:
        rgb, alpha, depth = _render_pinhole(splat, camera, bg, near)
        return SplatImage(rgb=rgb, alpha=alpha, depth=depth)
    warp = distortion_warp(camera=camera)
    rgb, alpha, depth = _render_pinhole(splat, warp.canvas, bg, near)
    return SplatImage(
        rgb=warp_image(rgb, warp=warp, nearest=False, border=(float(bg[0]), float(bg[1]), float(bg[2]))),
        alpha=warp_image(alpha, warp=warp, nearest=False, border=0.0),
        depth=warp_image(depth, warp=warp, nearest=True, border=float("inf")),
    )
