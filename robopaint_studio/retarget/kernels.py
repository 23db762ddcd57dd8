"""The per-frame retargeting objective, compiled (numba): the objective + IRLS normal equations in one pass
(:func:`evaluate`); :mod:`~robopaint_studio.retarget.lm_step` takes the solver's steps on it. This is the only
implementation of the objective; ``tests/reference_objective.py`` is a slow NumPy transcription of
this docstring that the tests hold the kernels to (values, gradients, normal equations), and finite
differences hold both to their derivatives.

Unknowns (NX = 22): ``x = [q (16), v (3), w (3)]``: the DexH13 joints (rad, ``DEXH13_JOINT_NAMES`` order) and
a twist of the PALM IN PALM AXES, applied by the retraction ``R_p <- R_p Exp(w)``, ``t_p <- t_p + R_p v``
(``T_p = [R_p | t_p]`` = ``T_world_palm`` = ``T_world_wrist @ T_WRIST_PALM``; the palm origin is the wrist's,
so this is also a wrist twist). Metres and radians throughout.

Objective (per frame t), with weights named as the fields of
:class:`~robopaint_studio.retarget.params.RetargetParams`::

    L(x) = L_tip + L_dir + L_tac + L_prior + L_smooth + L_coupling + L_pen

    L_tip   = lambda_pos / N  sum_i |p_i(x) - p*_i|                    N = 4 fingertips, metres
    L_dir   = lambda_dir / N  sum_i |d_i(x) - d*_i|                    unit pointing vectors (dimensionless)
    L_tac   = tactile_weight / M  sum_j w_j |p_NN(j)(x) - g_j|          metres
              w_j = c_j * sigmoid(force_k * (clip(F_j / force_full_scale, 0, 1) - force_f0))
    L_prior = wrist_prior_pos |t - t_prior|^2 + wrist_prior_rot |rot(R R_prior^T)|^2
              T_prior = T_meas @ T_wrist_offset(side)                  (glove wrist -> robot wrist)
    L_smooth   = smoothness (|q - q_prev|^2 + |t - t_prev|^2 + |rot(R R_prev^T)|^2)    (t - 1's solution)
    L_coupling = coupling sum_fingers (q_3 - c(q_2))^2                  (coupling_mode "soft")
    L_pen      = penetration_weight sum_k sum_o max(0, penetration_margin - sd_o(P_k))^2    (metres)

- Targets: ``p*_i``, ``g_j`` the glove fingertips and taxels scaled by ``hand_scale`` about the measured wrist
  (world frame); ``d*_i`` the glove's tip directions. ``p_i``, ``d_i``, ``p_NN(j)``: the DexH13 fingertip
  sites, distal-pad +y axes and the taxel paired with glove taxel j, by DexH13 FK at x. ``c_j``: the
  correspondence's pair weight; ``F_j`` the glove taxel's normal force (N). ``M``: the distinct glove taxels of
  the correspondence, fixed (pairs with ``w_j <= MIN_PAIR_WEIGHT`` are dropped from the solve but still count
  in M, so L_tac does not jump as contacts come and go).
- Norm terms (tip, dir, tactile: the paper's norms, not squared): residuals are formed in PALM axes,
  ``r = Hb p_local - R_p^T (target - w t_p)`` (w = 1 points, 0 directions; the norm is the world norm).
  The solver minimises each norm smoothed to ``sqrt(|r|^2 + eps^2) - eps`` (:data:`EPS_POS` = 0.1 mm for
  points, :data:`EPS_DIR` = 1e-3 for directions) by IRLS: weight ``coef / sqrt(|r|^2 + eps^2)`` on
  ``J^T J`` and ``J^T r`` (Gauss-Newton on the row Jacobians ``dr/dq_k = w Jv_k + Jw_k x p`` for the body's
  ancestor joints k, ``dr/dv = w I``, ``dr/dw_j = e_j x p``, from pinocchio's palm-frame Jacobian). ``g`` is
  the exact gradient of the smoothed objective. Reported values (``values``) are the exact, unsmoothed norms.
- Squared terms (prior, smoothness, soft coupling): Gauss-Newton. ``rot(M) = vee((M - M^T) / 2)`` =
  sin(angle) * axis (rotation vector to first order); the pose residuals are taken in WORLD axes
  (``t - t_ref``, ``rot(R_p R_ref,p^T)`` with ``R_ref,p = R_ref R_WRIST_PALM``, which equals the wrist-frame
  ``rot(R R_ref^T)``) and their gradient / Gauss-Newton block mapped to the palm twist by ``R_p^T``.
- Hard coupling (``coupling_mode "hard"``): not a term. Every joint_3 is replaced by c(joint_2) before FK
  and its Jacobian column folded into joint_2's (chain rule, slope c'); the LM step holds joint_3.
- Penetration (:mod:`~robopaint_studio.retarget.penetration_term`): ``P_k`` the hand's collision surface
  samples, ``sd_o`` the signed distance to object o (its mesh's convex pieces at its recorded pose, negative
  inside). Gauss-Newton on the hinge; objects without a mesh or a valid pose in the frame are left out.
- Joint limits: hard bounds of the LM step (projected Newton active set + clipping), not a term.
  ``1e-12`` on the joint diagonal keeps a joint no term moves solvable.
- ``c``: the DexH13 linkage joint_3 = c(joint_2), the PCHIP pieces of
  :data:`~robopaint_studio.models.dexh13.COUPLING_PCHIP_X` / ``COUPLING_PCHIP_C`` (slope 0 outside [0, 1.57]).

``values`` (7,) are the terms in :data:`TERM_NAMES` order (tips, directions, tactile, wrist prior, smoothness,
coupling, penetration; the wrist part of the smoothness counts in "smoothness").

Why compiled: a frame takes ~5 evaluations of ~130 rows; as numpy that is ~40 small array operations per
evaluation, whose per-call overhead (not the arithmetic) set the frame time at ~0.7 ms. Pinocchio still does
the kinematics: the caller runs ``computeJointJacobians`` and hands these kernels the body placements ``Hb``
(B, 4, 4) and the spatial Jacobian ``J6`` (6, 16; linear rows first, velocity at the palm origin), both
palm-frame (the model is rooted at the palm), so the model (ours or a vendor URDF) stays pinocchio's.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robopaint_studio.models.dexh13 import COUPLING_PCHIP_C, COUPLING_PCHIP_X, J2_IDX, NQ, NX

__all__ = [
    "EPS_DIR",
    "EPS_POS",
    "MIN_PAIR_WEIGHT",
    "N_TIPS",
    "TERM_NAMES",
    "apply_coupling",
    "coupling",
    "evaluate",
]

#: smoothing of the point norms (m) and of the unit-direction norms (dimensionless)
EPS_POS = 1e-4
EPS_DIR = 1e-3
#: tactile pairs whose weight w_j is at most this are left out of a frame's solve (they still count in M)
MIN_PAIR_WEIGHT = 1e-3
#: matched fingertips (index, middle, ring, thumb)
N_TIPS = 4
#: the order of :func:`evaluate`'s ``values``
TERM_NAMES: tuple[str, ...] = (
    "tip_position", "tip_direction", "tactile", "wrist_prior", "smoothness", "coupling", "penetration",
)  # fmt: skip

# compile-time constants of the kernels (numba freezes globals): joint_2 columns as a tuple, the PCHIP pieces
# as C-contiguous (nseg, 4) rows
_J2 = tuple(int(j) for j in J2_IDX)
_PX = np.ascontiguousarray(COUPLING_PCHIP_X, dtype=np.float64)
_PC = np.ascontiguousarray(COUPLING_PCHIP_C.T, dtype=np.float64)  # (nseg, 4): c0 dx^3 + c1 dx^2 + c2 dx + c3


@njit(cache=True, nogil=True)
def coupling(q2: float, px: np.ndarray, pc: np.ndarray) -> tuple[float, float]:
    """The vendor linkage joint_3 = c(joint_2) (PCHIP pieces ``px``, ``pc``): (value, slope; 0 outside)."""
    lo = px[0]
    hi = px[px.shape[0] - 1]
    inside = lo <= q2 <= hi
    x = min(max(q2, lo), hi)
    i = np.searchsorted(px, x, side="right") - 1
    i = min(max(i, 0), pc.shape[0] - 1)
    c0, c1, c2, c3 = pc[i, 0], pc[i, 1], pc[i, 2], pc[i, 3]
    dx = x - px[i]
    val = ((c0 * dx + c1) * dx + c2) * dx + c3
    slope = ((3.0 * c0 * dx + 2.0 * c1) * dx + c2) if inside else 0.0
    return val, slope


@njit(cache=True, nogil=True, inline="always")
def point_columns(
    b: int,
    px: float,
    py: float,
    pz: float,
    w: float,
    anc: np.ndarray,
    J6: np.ndarray,
    hard: bool,
    slope: np.ndarray,
    cols: np.ndarray,
    C: np.ndarray,
) -> int:
    """The palm-axes Jacobian of a point (w = 1) or direction (w = 0) ``(px, py, pz)`` (palm frame) on body
    ``b``: fills ``cols`` with the unknowns that move it (ancestor joints, then v (3), w (3)) and ``C[k]`` with
    its displacement per unit of ``cols[k]``; returns their count. With ``hard``, joint_3's column is folded
    into joint_2's (a chain: joint_2 precedes it)."""
    m = 0
    for k in range(4):
        j = anc[b, k]
        if j < 0:
            break
        jwx, jwy, jwz = J6[3, j], J6[4, j], J6[5, j]
        C[m, 0] = w * J6[0, j] + jwy * pz - jwz * py
        C[m, 1] = w * J6[1, j] + jwz * px - jwx * pz
        C[m, 2] = w * J6[2, j] + jwx * py - jwy * px
        cols[m] = j
        m += 1
    if hard:
        mm = 0
        for k in range(m):
            j = cols[k]
            if j % 4 == 3:
                sl = slope[j // 4]
                for kk in range(m):
                    if cols[kk] == j - 1:
                        C[kk, 0] += sl * C[k, 0]
                        C[kk, 1] += sl * C[k, 1]
                        C[kk, 2] += sl * C[k, 2]
            else:
                cols[mm] = j
                C[mm, 0], C[mm, 1], C[mm, 2] = C[k, 0], C[k, 1], C[k, 2]
                mm += 1
        m = mm
    for k in range(3):
        cols[m + k] = NQ + k
        C[m + k, 0] = 0.0
        C[m + k, 1] = 0.0
        C[m + k, 2] = 0.0
        C[m + k, k] = w
    # e_j x p
    cols[m + 3], C[m + 3, 0], C[m + 3, 1], C[m + 3, 2] = NQ + 3, 0.0, -pz, py
    cols[m + 4], C[m + 4, 0], C[m + 4, 1], C[m + 4, 2] = NQ + 4, pz, 0.0, -px
    cols[m + 5], C[m + 5, 0], C[m + 5, 1], C[m + 5, 2] = NQ + 5, -py, px, 0.0
    return m + 6


@njit(cache=True, nogil=True)
def evaluate(
    Hb: np.ndarray,
    J6: np.ndarray,
    row_body: np.ndarray,
    local_h: np.ndarray,
    coef: np.ndarray,
    eps2: np.ndarray,
    tgt: np.ndarray,
    group: np.ndarray,
    anc: np.ndarray,
    Tp: np.ndarray,
    q: np.ndarray,
    slope: np.ndarray,
    hard: bool,
    reg_t: np.ndarray,
    reg_R: np.ndarray,
    reg_w: np.ndarray,
    q_prev: np.ndarray,
    sm: float,
    wc: float,
    H: np.ndarray,
    g: np.ndarray,
    values: np.ndarray,
) -> float:
    """The smoothed objective at (q, palm pose ``Tp``) without the penetration term; fills the IRLS normal equations
    ``H`` (22, 22), the gradient ``g`` (22,) and ``values`` (7,): the exact term values (tips, directions, tactile:
    norms without eps; wrist prior, smoothness, coupling; the penetration slot 0). ``anc`` (B, 4): ancestor joint
    columns of each body (-1 padded); ``slope`` (4,): d joint_3 / d joint_2 per finger when ``hard`` (joint_3
    follows joint_2: its column is folded into joint_2's). Palm-pose references ``reg_t`` (2, 3), ``reg_R`` (2, 3,
    3) with weights ``reg_w`` (2, 2) (position, rotation; 0: off): the wrist prior (values[3]) and the wrist's
    smoothness to t-1 (values[4]). ``sm``: joint smoothness weight to ``q_prev`` (0: off), ``wc``: soft coupling
    weight."""
    H[:, :] = 0.0
    g[:] = 0.0
    values[:] = 0.0
    a00, a01, a02, t0 = Tp[0, 0], Tp[0, 1], Tp[0, 2], Tp[0, 3]
    a10, a11, a12, t1 = Tp[1, 0], Tp[1, 1], Tp[1, 2], Tp[1, 3]
    a20, a21, a22, t2 = Tp[2, 0], Tp[2, 1], Tp[2, 2], Tp[2, 3]
    f = 0.0
    cols = np.empty(10, dtype=np.int64)
    C = np.empty((10, 3))
    n = row_body.shape[0]
    for i in range(n):
        b = row_body[i]
        lx, ly, lz, w = local_h[i, 0], local_h[i, 1], local_h[i, 2], local_h[i, 3]
        px = Hb[b, 0, 0] * lx + Hb[b, 0, 1] * ly + Hb[b, 0, 2] * lz + Hb[b, 0, 3] * w
        py = Hb[b, 1, 0] * lx + Hb[b, 1, 1] * ly + Hb[b, 1, 2] * lz + Hb[b, 1, 3] * w
        pz = Hb[b, 2, 0] * lx + Hb[b, 2, 1] * ly + Hb[b, 2, 2] * lz + Hb[b, 2, 3] * w
        dx, dy, dz = tgt[i, 0] - w * t0, tgt[i, 1] - w * t1, tgt[i, 2] - w * t2
        rx = px - (a00 * dx + a10 * dy + a20 * dz)
        ry = py - (a01 * dx + a11 * dy + a21 * dz)
        rz = pz - (a02 * dx + a12 * dy + a22 * dz)
        rr = rx * rx + ry * ry + rz * rz
        s = math.sqrt(rr + eps2[i])
        c = coef[i]
        f += c * (s - math.sqrt(eps2[i]))
        values[group[i]] += c * math.sqrt(rr)
        om = c / s
        m = point_columns(b, px, py, pz, w, anc, J6, hard, slope, cols, C)
        for a in range(m):
            ca0, ca1, ca2 = om * C[a, 0], om * C[a, 1], om * C[a, 2]
            ia = cols[a]
            g[ia] += ca0 * rx + ca1 * ry + ca2 * rz
            for bb in range(a, m):
                v = ca0 * C[bb, 0] + ca1 * C[bb, 1] + ca2 * C[bb, 2]
                H[ia, cols[bb]] += v
    # the rows filled the upper triangle (their columns ascend): mirror it
    for a in range(NX):
        for bb in range(a + 1, NX):
            v = H[a, bb] + H[bb, a]
            H[a, bb] = v
            H[bb, a] = v
    f += _pose_reg(Tp, reg_t, reg_R, reg_w, H, g, values)
    f += _joint_reg(q, q_prev, sm, wc, H, g, values)
    return f


@njit(cache=True, nogil=True, inline="always")
def _pose_reg(
    Tp: np.ndarray, reg_t: np.ndarray, reg_R: np.ndarray, reg_w: np.ndarray, H: np.ndarray, g: np.ndarray, values
) -> float:
    """``sum_k wt_k |t - t_k|^2 + wr_k |rot(R R_k^T)|^2`` over the palm-pose references (rot(M) = vee of M's
    skew part, sin(angle) axis): adds its Gauss-Newton blocks w.r.t. the palm twist to (H, g) and its values
    (ref 0 -> values[3], ref 1 -> values[4]); returns the sum."""
    total = 0.0
    gv = np.zeros(3)
    gw = np.zeros(3)
    Hww = np.zeros((3, 3))
    ht = 0.0
    M = np.empty((3, 3))
    for k in range(reg_t.shape[0]):
        wt, wr = reg_w[k, 0], reg_w[k, 1]
        d0, d1, d2 = Tp[0, 3] - reg_t[k, 0], Tp[1, 3] - reg_t[k, 1], Tp[2, 3] - reg_t[k, 2]
        for a in range(3):
            for b in range(3):
                M[a, b] = Tp[a, 0] * reg_R[k, b, 0] + Tp[a, 1] * reg_R[k, b, 1] + Tp[a, 2] * reg_R[k, b, 2]
        r0, r1, r2 = 0.5 * (M[2, 1] - M[1, 2]), 0.5 * (M[0, 2] - M[2, 0]), 0.5 * (M[1, 0] - M[0, 1])
        v = wt * (d0 * d0 + d1 * d1 + d2 * d2) + wr * (r0 * r0 + r1 * r1 + r2 * r2)
        values[3 if k == 0 else 4] += v
        total += v
        gv[0] += 2.0 * wt * d0
        gv[1] += 2.0 * wt * d1
        gv[2] += 2.0 * wt * d2
        ht += 2.0 * wt
        if wr == 0.0:
            continue
        h = 0.5 * (M[0, 0] + M[1, 1] + M[2, 2])
        # Jr = h I - M / 2: d r / d (world angular velocity)
        for a in range(3):
            ja0 = (h if a == 0 else 0.0) - 0.5 * M[0, a]
            ja1 = (h if a == 1 else 0.0) - 0.5 * M[1, a]
            ja2 = (h if a == 2 else 0.0) - 0.5 * M[2, a]
            gw[a] += 2.0 * wr * (ja0 * r0 + ja1 * r1 + ja2 * r2)
            for b in range(3):
                jb0 = (h if b == 0 else 0.0) - 0.5 * M[0, b]
                jb1 = (h if b == 1 else 0.0) - 0.5 * M[1, b]
                jb2 = (h if b == 2 else 0.0) - 0.5 * M[2, b]
                Hww[a, b] += 2.0 * wr * (ja0 * jb0 + ja1 * jb1 + ja2 * jb2)
    # world axes -> palm twist: d/dv = R_p^T d/dt, d/dw = R_p^T d/dw_world, H_ww -> R_p^T H R_p
    for a in range(3):
        g[NQ + a] += Tp[0, a] * gv[0] + Tp[1, a] * gv[1] + Tp[2, a] * gv[2]
        g[NQ + 3 + a] += Tp[0, a] * gw[0] + Tp[1, a] * gw[1] + Tp[2, a] * gw[2]
        H[NQ + a, NQ + a] += ht
    for a in range(3):
        for b in range(3):
            s = 0.0
            for i in range(3):
                for j in range(3):
                    s += Tp[i, a] * Hww[i, j] * Tp[j, b]
            H[NQ + 3 + a, NQ + 3 + b] += s
    return total


@njit(cache=True, nogil=True, inline="always")
def _joint_reg(q: np.ndarray, q_prev: np.ndarray, sm: float, wc: float, H: np.ndarray, g: np.ndarray, values) -> float:
    """Joint smoothness ``sm |q - q_prev|^2`` (values[4]) and soft coupling ``wc sum (q3 - c(q2))^2``
    (values[5]); 1e-12 on the joint diagonal keeps a joint no term moves solvable."""
    total = 0.0
    for j in range(NQ):
        H[j, j] += 1e-12
    if sm > 0.0:
        v = 0.0
        for j in range(NQ):
            d = q[j] - q_prev[j]
            v += d * d
            g[j] += 2.0 * sm * d
            H[j, j] += 2.0 * sm
        values[4] += sm * v
        total += sm * v
    if wc > 0.0:
        v = 0.0
        for j in _J2:
            c3, d = coupling(q[j], _PX, _PC)
            r = q[j + 1] - c3
            v += r * r
            g[j] -= 2.0 * wc * d * r
            g[j + 1] += 2.0 * wc * r
            H[j, j] += 2.0 * wc * d * d
            H[j + 1, j + 1] += 2.0 * wc
            H[j, j + 1] -= 2.0 * wc * d
            H[j + 1, j] -= 2.0 * wc * d
        values[5] += wc * v
        total += wc * v
    return total


@njit(cache=True, nogil=True)
def apply_coupling(q: np.ndarray, q_eff: np.ndarray, slope: np.ndarray) -> None:
    """Hard coupling: ``q_eff`` = q with every joint_3 set to c(joint_2); ``slope`` (4,) the derivatives."""
    for k in range(4):
        j = _J2[k]
        v, d = coupling(q[j], _PX, _PC)
        q_eff[j + 1] = v
        slope[k] = d
