"""Projecting 3D Gaussians to 2D screen-space Gaussians for a pinhole camera (EWA splatting, Zwicker et al. 2001,
as 3D Gaussian Splatting does it): the local affine approximation of the perspective map at each mean (its
Jacobian ``J``), ``Sigma_2D = J W Sigma W^T J^T + 0.3 I`` (a low-pass filter of 0.3 px^2 so that no Gaussian falls
between pixel centres), ``Sigma = R S S^T R^T`` from the Gaussian's rotation and scales.

Pixel centres are at integer coordinates (the :class:`~robopaint_studio.camera.Camera` convention); depth is the
camera-frame z of the mean (metres). A Gaussian is kept when it is in front of ``near``, can reach an opacity of
1/255 somewhere and its footprint meets the image. The footprint is the exact box of pixels where its alpha
``o * exp(-q/2)`` (q the squared Mahalanobis distance) is at least 1/255, so nothing the compositor would draw is
cut off at a tile edge.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from robopaint_studio.camera import Camera
from robopaint_studio.geometry import invert_transform

from .gaussians import GaussianSplat
from .sh import view_colors

__all__ = ["LOW_PASS_PX2", "MIN_ALPHA", "ScreenGaussians", "project_gaussians"]

#: added to the 2D covariance's diagonal (pixels squared): the 3DGS anti-aliasing dilation
LOW_PASS_PX2 = 0.3
#: contributions below this alpha are skipped (and define the footprint)
MIN_ALPHA = 1.0 / 255.0
#: the Jacobian is evaluated at most this far outside the view (x/z, y/z in units of the half field of view):
#: beyond it the affine approximation blows up the footprint of Gaussians beside the camera
_JACOBIAN_FOV_CLAMP = 1.3


class ScreenGaussians(NamedTuple):
    """The visible Gaussians projected to the image, sorted front to back (n rows)."""

    #: (n,) index of each row's Gaussian in the splat
    ids: np.ndarray
    #: (n, 2) float64 mean in pixels (x right, y down)
    means: np.ndarray
    #: (n, 3) float64 inverse 2D covariance (a, b, c) = [[a, b], [b, c]], 1/px^2
    conics: np.ndarray
    #: (n,) float64 peak opacity
    opacities: np.ndarray
    #: (n, 3) float64 RGB seen from the camera (>= 0)
    colors: np.ndarray
    #: (n,) float64 camera-frame z of the mean, metres
    depths: np.ndarray
    #: (n, 4) int32 inclusive pixel box (x0, x1, y0, y1) of the footprint, inside the image
    boxes: np.ndarray


@njit(cache=True, nogil=True)
def _project_kernel(
    positions: np.ndarray,
    scales: np.ndarray,
    quats_wxyz: np.ndarray,
    opacities: np.ndarray,
    T_cam_world: np.ndarray,
    K: np.ndarray,
    width: int,
    height: int,
    near: float,
    lim_x: float,
    lim_y: float,
    low_pass: float,
    min_alpha: float,
    means: np.ndarray,
    conics: np.ndarray,
    depths: np.ndarray,
    boxes: np.ndarray,
) -> np.ndarray:
    """Fills the per-Gaussian outputs; returns the (N,) visibility mask."""
    n = positions.shape[0]
    visible = np.zeros(n, dtype=np.bool_)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    W = T_cam_world[:3, :3]
    sigma = np.empty((3, 3))
    M = np.empty((3, 3))
    T = np.empty((2, 3))
    for i in range(n):
        o = opacities[i]
        if o < min_alpha:
            continue
        px = W[0, 0] * positions[i, 0] + W[0, 1] * positions[i, 1] + W[0, 2] * positions[i, 2] + T_cam_world[0, 3]
        py = W[1, 0] * positions[i, 0] + W[1, 1] * positions[i, 1] + W[1, 2] * positions[i, 2] + T_cam_world[1, 3]
        pz = W[2, 0] * positions[i, 0] + W[2, 1] * positions[i, 1] + W[2, 2] * positions[i, 2] + T_cam_world[2, 3]
        if pz <= near:
            continue
        qw, qx, qy, qz = quats_wxyz[i, 0], quats_wxyz[i, 1], quats_wxyz[i, 2], quats_wxyz[i, 3]
        qn = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw / qn, qx / qn, qy / qn, qz / qn
        sx, sy, sz = scales[i, 0], scales[i, 1], scales[i, 2]
        # M = R(q) diag(s): Sigma = M M^T
        M[0, 0] = (1.0 - 2.0 * (qy * qy + qz * qz)) * sx
        M[0, 1] = 2.0 * (qx * qy - qw * qz) * sy
        M[0, 2] = 2.0 * (qx * qz + qw * qy) * sz
        M[1, 0] = 2.0 * (qx * qy + qw * qz) * sx
        M[1, 1] = (1.0 - 2.0 * (qx * qx + qz * qz)) * sy
        M[1, 2] = 2.0 * (qy * qz - qw * qx) * sz
        M[2, 0] = 2.0 * (qx * qz - qw * qy) * sx
        M[2, 1] = 2.0 * (qy * qz + qw * qx) * sy
        M[2, 2] = (1.0 - 2.0 * (qx * qx + qy * qy)) * sz
        for r in range(3):
            for c in range(3):
                sigma[r, c] = M[r, 0] * M[c, 0] + M[r, 1] * M[c, 1] + M[r, 2] * M[c, 2]
        tx = min(lim_x, max(-lim_x, px / pz)) * pz
        ty = min(lim_y, max(-lim_y, py / pz)) * pz
        j00, j02 = fx / pz, -fx * tx / (pz * pz)
        j11, j12 = fy / pz, -fy * ty / (pz * pz)
        for c in range(3):  # T = J W
            T[0, c] = j00 * W[0, c] + j02 * W[2, c]
            T[1, c] = j11 * W[1, c] + j12 * W[2, c]
        a = b = d = 0.0
        for r in range(3):
            for c in range(3):
                a += T[0, r] * sigma[r, c] * T[0, c]
                b += T[0, r] * sigma[r, c] * T[1, c]
                d += T[1, r] * sigma[r, c] * T[1, c]
        a += low_pass
        d += low_pass
        det = a * d - b * b
        if det <= 0.0:
            continue
        u = fx * px / pz + cx
        v = fy * py / pz + cy
        q_max = 2.0 * math.log(o / min_alpha)  # alpha >= min_alpha inside q <= q_max
        ex, ey = math.sqrt(q_max * a), math.sqrt(q_max * d)
        x0, x1 = max(0, math.ceil(u - ex)), min(width - 1, math.floor(u + ex))
        y0, y1 = max(0, math.ceil(v - ey)), min(height - 1, math.floor(v + ey))
        if x0 > x1 or y0 > y1:
            continue
        visible[i] = True
        means[i, 0], means[i, 1] = u, v
        conics[i, 0], conics[i, 1], conics[i, 2] = d / det, -b / det, a / det
        depths[i] = pz
        boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3] = x0, x1, y0, y1
    return visible


def project_gaussians(splat: GaussianSplat, *, camera: Camera, near: float = 0.01) -> ScreenGaussians:
    """The Gaussians of ``splat`` (in the world frame: align it first) that a pinhole ``camera`` (its K and size;
    distortion is not applied here) sees, projected and sorted by depth. ``near``: metres."""
    n = len(splat)
    T_cam_world = invert_transform(camera.T_world_cam)
    K = np.asarray(camera.K, dtype=np.float64)
    lim_x = _JACOBIAN_FOV_CLAMP * max(K[0, 2], camera.width - K[0, 2]) / K[0, 0]
    lim_y = _JACOBIAN_FOV_CLAMP * max(K[1, 2], camera.height - K[1, 2]) / K[1, 1]
    means, conics = np.empty((n, 2)), np.empty((n, 3))
    depths, boxes = np.empty(n), np.empty((n, 4), dtype=np.int32)
    visible = _project_kernel(
        splat.positions, splat.scales, splat.rotations_wxyz, splat.opacities, T_cam_world, K,
        camera.width, camera.height, float(near), lim_x, lim_y, LOW_PASS_PX2, MIN_ALPHA,
        means, conics, depths, boxes,
    )  # fmt: skip
    kept = np.flatnonzero(visible)
    order = kept[np.argsort(depths[kept], kind="stable")]
    eye = np.asarray(camera.T_world_cam, dtype=np.float64)[:3, 3]
    return ScreenGaussians(
        ids=order,
        means=means[order],
        conics=conics[order],
        opacities=splat.opacities[order].astype(np.float64),
        colors=view_colors(splat.sh, index=order, positions=splat.positions, eye=eye),
        depths=depths[order],
        boxes=boxes[order],
    )
