"""The retargeting's penetration term, compiled (numba): the DexH13's collision surface kept out of the
episode's objects. Documented with the rest of the objective in :mod:`~robopaint_studio.retarget.kernels`::

    L_pen = penetration_weight  sum_k sum_o max(0, penetration_margin - sd_o(P_k(x)))^2

``P_k``: the hand's collision surface samples (:attr:`~robopaint_studio.models.hand_kinematics.HandKinematics.
collision_points`) in the world at x; ``sd_o``: the signed distance to object o at its recorded pose, the
union of its convex pieces (:mod:`~robopaint_studio.retarget.object_hulls`; negative inside). Gauss-Newton on
``h = margin - sd``: ``dh/dx = -n . dP/dx`` with n the outward normal of the plane that sets sd (the point's
displacement per unknown is the tip rows' own, :func:`~robopaint_studio.retarget.kernels.point_columns`). A
point is tested against an object (a piece) only within its bounding sphere grown by the margin: with margin 0
that is exact (no point outside a sphere is inside it).

Why a squared hinge: it is zero and flat wherever the hand is clear of the objects, so it changes nothing in
free motion, and its pull grows with the depth, so a firm weight keeps the fingers at the surface that the
tactile term draws them to (the physics check's object would otherwise be pushed away).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robopaint_studio.retarget.kernels import point_columns

__all__ = ["PENETRATION_TERM", "penetration_term"]

#: the term's index in :data:`~robopaint_studio.retarget.kernels.TERM_NAMES` (its ``values`` slot)
PENETRATION_TERM = 6


@njit(cache=True, nogil=True)
def penetration_term(
    Hb: np.ndarray,
    J6: np.ndarray,
    point_body: np.ndarray,
    point_local: np.ndarray,
    anc: np.ndarray,
    slope: np.ndarray,
    hard: bool,
    Tp: np.ndarray,
    T_object_world: np.ndarray,
    object_on: np.ndarray,
    planes: np.ndarray,
    piece_planes: np.ndarray,
    object_pieces: np.ndarray,
    piece_spheres: np.ndarray,
    object_spheres: np.ndarray,
    weight: float,
    margin: float,
    H: np.ndarray,
    g: np.ndarray,
    values: np.ndarray,
) -> float:
    """Adds L_pen's Gauss-Newton blocks to ``H`` (22, 22, both triangles) and ``g``, its value to
    ``values[PENETRATION_TERM]``; returns it. ``Hb`` (B, 4, 4): palm-frame placements of every body of the
    hand; ``point_body`` / ``point_local`` (n,), (n, 3): the collision samples; ``T_object_world`` (K, 4, 4)
    (world -> object) of the objects with ``object_on`` (K,) true; the rest: the stacked hulls of
    :class:`~robopaint_studio.retarget.object_hulls.ObjectHulls`."""
    total = 0.0
    cols = np.empty(10, dtype=np.int64)
    C = np.empty((10, 3))
    a = np.empty(10)
    for i in range(point_body.shape[0]):
        b = point_body[i]
        lx, ly, lz = point_local[i, 0], point_local[i, 1], point_local[i, 2]
        px = Hb[b, 0, 0] * lx + Hb[b, 0, 1] * ly + Hb[b, 0, 2] * lz + Hb[b, 0, 3]
        py = Hb[b, 1, 0] * lx + Hb[b, 1, 1] * ly + Hb[b, 1, 2] * lz + Hb[b, 1, 3]
        pz = Hb[b, 2, 0] * lx + Hb[b, 2, 1] * ly + Hb[b, 2, 2] * lz + Hb[b, 2, 3]
        wx = Tp[0, 0] * px + Tp[0, 1] * py + Tp[0, 2] * pz + Tp[0, 3]
        wy = Tp[1, 0] * px + Tp[1, 1] * py + Tp[1, 2] * pz + Tp[1, 3]
        wz = Tp[2, 0] * px + Tp[2, 1] * py + Tp[2, 2] * pz + Tp[2, 3]
        m = -1  # the point's columns, built on its first penetration
        for k in range(object_on.shape[0]):
            if not object_on[k]:
                continue
            T = T_object_world[k]
            ox = T[0, 0] * wx + T[0, 1] * wy + T[0, 2] * wz + T[0, 3]
            oy = T[1, 0] * wx + T[1, 1] * wy + T[1, 2] * wz + T[1, 3]
            oz = T[2, 0] * wx + T[2, 1] * wy + T[2, 2] * wz + T[2, 3]
            s = object_spheres[k]
            if (ox - s[0]) ** 2 + (oy - s[1]) ** 2 + (oz - s[2]) ** 2 > (s[3] + margin) ** 2:
                continue
            sd = math.inf
            best = -1
            for pc in range(object_pieces[k], object_pieces[k + 1]):
                s = piece_spheres[pc]
                if (ox - s[0]) ** 2 + (oy - s[1]) ** 2 + (oz - s[2]) ** 2 > (s[3] + margin) ** 2:
                    continue
                d_piece = -math.inf
                arg = -1
                for j in range(piece_planes[pc], piece_planes[pc + 1]):
                    d = planes[j, 0] * ox + planes[j, 1] * oy + planes[j, 2] * oz + planes[j, 3]
                    if d > d_piece:
                        d_piece, arg = d, j
                if d_piece < sd:
                    sd, best = d_piece, arg
            h = margin - sd
            if best < 0 or h <= 0.0:
                continue
            # the plane's outward normal: object -> world (R_ow^T) -> palm axes (R_p^T)
            nx, ny, nz = planes[best, 0], planes[best, 1], planes[best, 2]
            n0 = T[0, 0] * nx + T[1, 0] * ny + T[2, 0] * nz
            n1 = T[0, 1] * nx + T[1, 1] * ny + T[2, 1] * nz
            n2 = T[0, 2] * nx + T[1, 2] * ny + T[2, 2] * nz
            q0 = Tp[0, 0] * n0 + Tp[1, 0] * n1 + Tp[2, 0] * n2
            q1 = Tp[0, 1] * n0 + Tp[1, 1] * n1 + Tp[2, 1] * n2
            q2 = Tp[0, 2] * n0 + Tp[1, 2] * n1 + Tp[2, 2] * n2
            if m < 0:
                m = point_columns(b, px, py, pz, 1.0, anc, J6, hard, slope, cols, C)
            v = weight * h * h
            total += v
            for c in range(m):
                a[c] = q0 * C[c, 0] + q1 * C[c, 1] + q2 * C[c, 2]  # d sd / d x_col
                g[cols[c]] -= 2.0 * weight * h * a[c]
            for c in range(m):
                for cc in range(m):
                    H[cols[c], cols[cc]] += 2.0 * weight * a[c] * a[cc]
    values[PENETRATION_TERM] += total
    return total
