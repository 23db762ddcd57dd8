"""One Levenberg-Marquardt step of the per-frame solve, compiled (numba): on the normal equations of
:func:`~robopaint_studio.retarget.kernels.evaluate`, over ``x = [q (16), palm twist (v, w) in palm axes]``,
with the joint box as hard bounds (a projected Newton active set, then clipping) and the palm retraction
``R_p <- R_p Exp(w)``, ``t_p <- t_p + R_p v``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from robopaint_studio.models.dexh13 import NQ, NX

__all__ = ["lm_step"]


@njit(cache=True, nogil=True)
def lm_step(
    H: np.ndarray,
    g: np.ndarray,
    mu: float,
    q: np.ndarray,
    Tp: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    hard: bool,
    q_new: np.ndarray,
    Tp_new: np.ndarray,
) -> tuple[float, float]:
    """One damped Gauss-Newton step from (q, Tp): the projected-Newton active set on the joint box (a joint at
    a bound whose gradient pushes outward is held there; every joint_3 when ``hard``), Marquardt damping
    ``mu diag(H)``, a Cholesky solve (least squares if the system is not positive definite), the step clipped
    to the box. Fills ``q_new`` (16,) and ``Tp_new`` (4, 4); returns (the undamped model's predicted
    decrease, |step|^2)."""
    free = np.empty(NX, dtype=np.int64)
    nf = 0
    for j in range(NQ):
        at_lo = q[j] <= lo[j] + 1e-12
        at_hi = q[j] >= hi[j] - 1e-12
        fixed = (at_lo and g[j] > 0.0) or (at_hi and g[j] < 0.0) or (hard and j % 4 == 3)
        if not fixed:
            free[nf] = j
            nf += 1
    for j in range(NQ, NX):
        free[nf] = j
        nf += 1
    A = np.empty((nf, nf))
    b = np.empty(nf)
    for a in range(nf):
        b[a] = g[free[a]]
        for c in range(nf):
            A[a, c] = H[free[a], free[c]]
        A[a, a] *= 1.0 + mu
    s = _spd_solve(A, b)
    pred = 0.0
    for a in range(nf):
        hs = 0.0
        for c in range(nf):
            hs += H[free[a], free[c]] * s[c]
        pred += b[a] * s[a] - 0.5 * s[a] * hs
    step = np.zeros(NX)
    ssq = 0.0
    for a in range(nf):
        step[free[a]] = -s[a]
        ssq += s[a] * s[a]
    for j in range(NQ):
        q_new[j] = min(max(q[j] + step[j], lo[j]), hi[j])
        if hard and j % 4 == 3:
            q_new[j] = q[j]
    _retract_palm(Tp, step, Tp_new)
    return pred, ssq


@njit(cache=True, nogil=True)
def _spd_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve A x = b for a symmetric A by Cholesky (in place in A); least squares when A is not SPD."""
    n = A.shape[0]
    L = A.copy()
    ok = True
    for j in range(n):
        d = L[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            ok = False
            break
        d = math.sqrt(d)
        L[j, j] = d
        for i in range(j + 1, n):
            v = L[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / d
    if not ok:
        return np.linalg.lstsq(A, b)[0]
    y = np.empty(n)
    for i in range(n):
        v = b[i]
        for k in range(i):
            v -= L[i, k] * y[k]
        y[i] = v / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        v = y[i]
        for k in range(i + 1, n):
            v -= L[k, i] * x[k]
        x[i] = v / L[i, i]
    return x


@njit(cache=True, nogil=True)
def _retract_palm(Tp: np.ndarray, step: np.ndarray, out: np.ndarray) -> None:
    """``out`` = the palm pose moved by the palm-frame twist ``step[16:22]`` = (v, w): R_p Exp(w), t + R_p v
    (Rodrigues)."""
    v0, v1, v2 = step[NQ], step[NQ + 1], step[NQ + 2]
    wx, wy, wz = step[NQ + 3], step[NQ + 4], step[NQ + 5]
    th2 = wx * wx + wy * wy + wz * wz
    if th2 < 1e-16:
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    E = np.empty((3, 3))
    E[0, 0], E[0, 1], E[0, 2] = 1.0 - b * (wy * wy + wz * wz), b * wx * wy - a * wz, b * wx * wz + a * wy
    E[1, 0], E[1, 1], E[1, 2] = b * wx * wy + a * wz, 1.0 - b * (wx * wx + wz * wz), b * wy * wz - a * wx
    E[2, 0], E[2, 1], E[2, 2] = b * wx * wz - a * wy, b * wy * wz + a * wx, 1.0 - b * (wx * wx + wy * wy)
    for r in range(3):
        for c in range(3):
            out[r, c] = Tp[r, 0] * E[0, c] + Tp[r, 1] * E[1, c] + Tp[r, 2] * E[2, c]
        out[r, 3] = Tp[r, 3] + Tp[r, 0] * v0 + Tp[r, 1] * v1 + Tp[r, 2] * v2
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = 0.0, 0.0, 0.0, 1.0
