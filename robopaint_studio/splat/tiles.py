"""Tile binning and front-to-back compositing of screen-space Gaussians (compiled, one core).

Binning: the image is cut into ``TILE`` x ``TILE`` pixel tiles; each Gaussian is listed in every tile its
footprint box meets, by a counting sort over the Gaussians in depth order, so each tile's list is front to back
without sorting (tile, depth) keys.

Compositing, per tile, Gaussian by Gaussian over the pixels of its box (each row cut to the ellipse where its
alpha can reach 1/255): ``alpha = min(0.99, o exp(-q/2))``,
skipped below 1/255; colour += T alpha c; T *= 1 - alpha. A pixel stops once its transmittance T falls below
1e-4 *after* adding the Gaussian that took it there (the INRIA code stops before it, dropping up to ~1 % of a
pixel's colour); a tile stops when all its pixels have. Depth accumulates T alpha z the same way.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["MAX_ALPHA", "TILE", "TRANSMITTANCE_STOP", "bin_to_tiles", "composite_tiles"]

TILE = 16
MAX_ALPHA = 0.99
TRANSMITTANCE_STOP = 1e-4


@njit(cache=True, nogil=True)
def bin_to_tiles(boxes: np.ndarray, tiles_x: int, tiles_y: int, tile: int) -> tuple[np.ndarray, np.ndarray]:
    """``(starts, members)``: tile ``t`` (row-major) lists Gaussians ``members[starts[t]:starts[t + 1]]``, in the
    order of ``boxes`` (n, 4) inclusive pixel boxes (x0, x1, y0, y1)."""
    counts = np.zeros(tiles_x * tiles_y + 1, dtype=np.int64)
    for g in range(boxes.shape[0]):
        for ty in range(boxes[g, 2] // tile, boxes[g, 3] // tile + 1):
            for tx in range(boxes[g, 0] // tile, boxes[g, 1] // tile + 1):
                counts[ty * tiles_x + tx + 1] += 1
    starts = np.cumsum(counts)
    fill = starts[:-1].copy()
    members = np.empty(starts[-1], dtype=np.int32)
    for g in range(boxes.shape[0]):
        for ty in range(boxes[g, 2] // tile, boxes[g, 3] // tile + 1):
            for tx in range(boxes[g, 0] // tile, boxes[g, 1] // tile + 1):
                t = ty * tiles_x + tx
                members[fill[t]] = g
                fill[t] += 1
    return starts, members


@njit(cache=True, nogil=True)
def composite_tiles(
    starts: np.ndarray,
    members: np.ndarray,
    means: np.ndarray,
    conics: np.ndarray,
    opacities: np.ndarray,
    colors: np.ndarray,
    depths: np.ndarray,
    boxes: np.ndarray,
    width: int,
    height: int,
    tile: int,
    min_alpha: float,
    rgb: np.ndarray,
    transmittance: np.ndarray,
    depth_sum: np.ndarray,
) -> None:
    """Composites every tile into ``rgb`` (H, W, 3; colour without background), ``transmittance`` (H, W; start
    at 1) and ``depth_sum`` (H, W; sum of T alpha z), all zero/one-initialised by the caller."""
    tiles_x = (width + tile - 1) // tile
    tiles_y = (height + tile - 1) // tile
    for ty in range(tiles_y):
        ty0, ty1 = ty * tile, min(height, (ty + 1) * tile) - 1
        for tx in range(tiles_x):
            tx0, tx1 = tx * tile, min(width, (tx + 1) * tile) - 1
            remaining = (ty1 - ty0 + 1) * (tx1 - tx0 + 1)
            t = ty * tiles_x + tx
            for m in range(starts[t], starts[t + 1]):
                g = members[m]
                u, v = means[g, 0], means[g, 1]
                ca, cb, cc = conics[g, 0], conics[g, 1], conics[g, 2]
                o, z = opacities[g], depths[g]
                r, gr, bl = colors[g, 0], colors[g, 1], colors[g, 2]
                q_max = 2.0 * np.log(o / min_alpha)
                for y in range(max(ty0, boxes[g, 2]), min(ty1, boxes[g, 3]) + 1):
                    dy = y - v
                    # this row's span of the ellipse q <= q_max (outside it alpha < min_alpha): a thin tilted
                    # Gaussian fills little of its box; the alpha test below stays the exact criterion
                    half_b = cb * dy
                    disc = half_b * half_b - ca * (cc * dy * dy - q_max)
                    if disc < 0.0:
                        continue
                    root = np.sqrt(disc)
                    x_lo = max(tx0, boxes[g, 0], int(np.floor(u + (-half_b - root) / ca)))
                    x_hi = min(tx1, boxes[g, 1], int(np.ceil(u + (-half_b + root) / ca)))
                    for x in range(x_lo, x_hi + 1):
                        T = transmittance[y, x]
                        if T < TRANSMITTANCE_STOP:
                            continue
                        dx = x - u
                        power = -0.5 * (ca * dx * dx + cc * dy * dy) - cb * dx * dy
                        if power > 0.0:  # rounding on a near-singular conic
                            continue
                        alpha = min(MAX_ALPHA, o * np.exp(power))
                        if alpha < min_alpha:
                            continue
                        w = T * alpha
                        rgb[y, x, 0] += w * r
                        rgb[y, x, 1] += w * gr
                        rgb[y, x, 2] += w * bl
                        depth_sum[y, x] += w * z
                        T *= 1.0 - alpha
                        transmittance[y, x] = T
                        if T < TRANSMITTANCE_STOP:
                            remaining -= 1
                if remaining == 0:
                    break
