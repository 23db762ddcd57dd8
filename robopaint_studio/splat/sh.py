"""Real spherical harmonics as 3D Gaussian Splatting uses them (degree 0-3, the INRIA code's basis constants and
signs): the basis, the view-dependent colour, and the coefficients of a rotated splat.

A Gaussian's colour seen along the unit direction ``d`` (from the camera centre to the Gaussian's centre, in the
splat's frame) is ``max(0, sum_k sh[k] * Y_k(d) + 0.5)`` per RGB channel.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .errors import SplatError

__all__ = ["SH_C0", "SH_C1", "SH_C2", "SH_C3", "rotate_sh", "sh_basis", "sh_colors", "view_colors"]

SH_C0 = 0.28209479177387814
SH_C1 = 0.4886025119029199
SH_C2 = (1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396)
SH_C3 = (
    -0.5900435899266435,
    2.890611442640554,
    -0.4570457994644658,
    0.3731763325901154,
    -0.4570457994644658,
    1.445305721320277,
    -0.5900435899266435,
)


@njit(cache=True, nogil=True)
def _basis_row(x: float, y: float, z: float, k: int, out: np.ndarray) -> None:
    """The first ``k`` basis values at the unit direction (x, y, z) into ``out`` (the one definition)."""
    out[0] = SH_C0
    if k > 1:
        out[1] = -SH_C1 * y
        out[2] = SH_C1 * z
        out[3] = -SH_C1 * x
    if k > 4:
        xx, yy, zz = x * x, y * y, z * z
        out[4] = SH_C2[0] * x * y
        out[5] = SH_C2[1] * y * z
        out[6] = SH_C2[2] * (2.0 * zz - xx - yy)
        out[7] = SH_C2[3] * x * z
        out[8] = SH_C2[4] * (xx - yy)
        if k > 9:
            out[9] = SH_C3[0] * y * (3.0 * xx - yy)
            out[10] = SH_C3[1] * x * y * z
            out[11] = SH_C3[2] * y * (4.0 * zz - xx - yy)
            out[12] = SH_C3[3] * z * (2.0 * zz - 3.0 * xx - 3.0 * yy)
            out[13] = SH_C3[4] * x * (4.0 * zz - xx - yy)
            out[14] = SH_C3[5] * z * (xx - yy)
            out[15] = SH_C3[6] * x * (xx - 3.0 * yy)


@njit(cache=True, nogil=True)
def _basis_all(directions: np.ndarray, k: int) -> np.ndarray:
    out = np.empty((directions.shape[0], k))
    for i in range(directions.shape[0]):
        _basis_row(directions[i, 0], directions[i, 1], directions[i, 2], k, out[i])
    return out


@njit(cache=True, nogil=True)
def _colors_kernel(sh: np.ndarray, index: np.ndarray, positions: np.ndarray, centre: np.ndarray) -> np.ndarray:
    k = sh.shape[1]
    basis = np.empty(k)
    out = np.empty((index.shape[0], 3))
    for row in range(index.shape[0]):
        g = index[row]
        dx = positions[g, 0] - centre[0]
        dy = positions[g, 1] - centre[1]
        dz = positions[g, 2] - centre[2]
        norm = np.sqrt(dx * dx + dy * dy + dz * dz)
        norm = norm if norm > 0.0 else 1.0
        _basis_row(dx / norm, dy / norm, dz / norm, k, basis)
        for c in range(3):
            value = 0.5
            for j in range(k):
                value += basis[j] * sh[g, j, c]
            out[row, c] = max(value, 0.0)
    return out


def _degree(k: int) -> int:
    degree = int(round(np.sqrt(k))) - 1
    if (degree + 1) ** 2 != k or not 0 <= degree <= 3:
        raise SplatError(f"SH coefficients per channel must be 1, 4, 9 or 16 (degree 0-3), got {k}")
    return degree


def sh_basis(directions: np.ndarray, *, degree: int) -> np.ndarray:
    """(N, (degree + 1) ** 2) float64 basis values at (N, 3) unit ``directions``."""
    k = (degree + 1) ** 2
    _degree(k)
    return _basis_all(np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3), k)


def sh_colors(sh: np.ndarray, *, directions: np.ndarray) -> np.ndarray:
    """(N, 3) float64 RGB (>= 0, not clipped above) of (N, K, 3) coefficients seen along (N, 3) unit directions."""
    basis = sh_basis(directions, degree=_degree(sh.shape[1]))
    rgb = np.einsum("nk,nkc->nc", basis, sh, dtype=np.float64) + 0.5
    return np.maximum(rgb, 0.0, out=rgb)


def view_colors(sh: np.ndarray, *, index: np.ndarray, positions: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """(len(index), 3) float64 RGB (>= 0) of the Gaussians ``index`` (into (N, K, 3) ``sh`` and (N, 3)
    ``positions``) seen from the point ``eye`` (same frame as ``positions``), without gathering their
    coefficients first (a capture's SH is most of its memory)."""
    _degree(sh.shape[1])
    return _colors_kernel(sh, np.asarray(index, dtype=np.int64), positions, np.asarray(eye, dtype=np.float64))


def _fibonacci_sphere(count: int) -> np.ndarray:
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    phi = np.pi * (1.0 + 5.0**0.5) * i
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def rotate_sh(sh: np.ndarray, *, R_new_old: np.ndarray) -> np.ndarray:
    """(N, K, 3) float32 coefficients that give, along ``R_new_old @ d``, the colour ``sh`` gives along ``d``: the
    coefficients of a splat whose frame is rotated by ``R_new_old`` (3, 3). Each SH band is closed under rotation,
    so the (K, K) map is found exactly (up to rounding) by least squares on sampled directions."""
    degree = _degree(sh.shape[1])
    if degree == 0:  # isotropic
        return np.array(sh, dtype=np.float32)
    directions_new = _fibonacci_sphere(96)
    basis_new = sh_basis(directions_new, degree=degree)
    basis_old = sh_basis(directions_new @ np.asarray(R_new_old, dtype=np.float64), degree=degree)  # R^T d per row
    # basis_old = basis_new @ X  =>  colour = basis_old . sh = basis_new . (X @ sh)
    X, *_ = np.linalg.lstsq(basis_new, basis_old, rcond=None)
    # float32 with a planned contraction: 30x faster than a float64 einsum on a capture's millions of Gaussians
    # (6 s for 500k at degree 3), for ~1e-6 of rounding on coefficients of order 1
    return np.einsum("kj,njc->nkc", X.astype(np.float32), np.asarray(sh, dtype=np.float32), optimize=True)
