"""A batched episode solver: every frame of an episode at once, with stacked arrays.

:func:`solve_episode_batched` minimises the same per-frame objective as
:func:`~robopaint_studio.retarget.solver.solve_episode` (the same Levenberg-Marquardt / IRLS iteration, the
same palm-frame twist, hard-bound active set, damping and acceptance tests, see
:mod:`~robopaint_studio.retarget.solver`), but vectorised over frames: DexH13 FK and joint Jacobians of all
frames in one pass of numpy products per joint (:class:`BatchKinematics`; every DexH13 joint is a revolute
about a joint-frame axis, else it falls back to one pinocchio call per frame), residuals, per-body moments,
the (n, 22, 22) normal equations, batched ``np.linalg.solve``, bounds projection and acceptance tests as
(n, ...) arrays. Frames that have converged drop out of the batch.

Frames are coupled only by the smoothness term of frame t to the solution of frame t - 1, and the
sequential solver's result is a causal recursion ``x_t = argmin L_t(x; x_{t-1})``. The batched solver
reaches the same fixed point by Jacobi sweeps: every frame whose neighbour ``x_{t-1}`` moved in the last
sweep (by more than ``sweep_tol``) is re-solved given the previous sweep's neighbours; a frame whose
neighbour did not move is final (a sweep runs at most ``sweep_iterations`` LM iterations per frame; an
unconverged frame goes on in the next sweep, with fresh neighbours). Each sweep is followed by a linearised
forward pass that carries every frame's change through the chain (``dx_t += H_t^-1 C dx_{t-1}``, C the
smoothness coupling), so that a re-solve with new parameters needs a few sweeps rather than one per frame of
a slowly decaying mode. The batched solve pays off for re-solves from ``warm``; a cold solve is the
sequential pass plus a polish, slower than the sequential solver alone.

Initial guess: ``warm`` (an :class:`~robopaint_studio.retarget.solver.EpisodeSolution`, e.g. the GUI's
solution for the previous slider value), else a sequential pass of the per-frame solver (the fast warm-started
chain; the batched sweeps then only polish it). The losses reported are evaluated at the final solution with
its final neighbours, exactly as the sequential solver reports them.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from robopaint_studio.models.dexh13 import T_WRIST_PALM
from robopaint_studio.retarget.frame_state import _R_WRIST_PALM, EPS9, J2_IDX, J3_IDX, NQ, NX, coupling_value_and_slope
from robopaint_studio.retarget.solver import (
    _BASE_P,
    _T_PALM_WRIST,
    _TERM_NAMES,
    ABS_TOL,
    REL_TOL,
    EpisodeInputs,
    EpisodeSolution,
    SolutionCache,
    _Fused,
    _is_cancelled,
    _params_hash,
    _plan,
    pair_weights,
    solve_episode,
)
from robopaint_studio.retarget.terms import MIN_PAIR_WEIGHT, N_TIPS

__all__ = ["BatchKinematics", "solve_episode_batched"]

#: relative decrease of a frame's objective below which the batched LM stops: by default the sequential
#: solver's warm-start tolerance (1e-2), so that a re-solve does as little work as the sequential one. That
#: stop leaves a path-dependent slack (mm-level on flat objectives): pass a smaller ``rel_tol`` (and patch
#: ``solver.REL_TOL`` alike) to compare converged solutions point by point (see the tests)
BATCH_REL_TOL = REL_TOL
_EYE3 = np.eye(3)


# ---------------------------------------------------------------------------------------------------------------
# Vectorised FK + Jacobians


class BatchKinematics:
    """Palm-frame placements of the solver's bodies and the palm-frame spatial Jacobian (pinocchio's
    ``data.oMi`` / ``data.J`` after ``computeJointJacobians``) for n configurations at once.

    Vectorised when every joint is a revolute about a joint-frame axis (pinocchio RX / RY / RZ, all DexH13
    joints) and maps to one of the 16 columns; otherwise one pinocchio call per frame."""

    def __init__(self, fu: _Fused) -> None:
        self.fu = fu
        model = fu.model
        self.bodies = list(fu.kin._body_list)  # noqa: SLF001  (pinocchio joint ids, fu.refs order)
        col_of_q = {int(q): c for c, q in enumerate(fu.q_idx)}
        self.joints: list[tuple[int, int, int, np.ndarray, int]] = []
        ok = model.nq == NQ and model.nv == NQ
        for j in range(1, model.njoints):
            name = model.joints[j].shortname()
            axis = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}.get(name)
            col = col_of_q.get(int(model.joints[j].idx_q))
            if axis is None or col is None or int(model.joints[j].idx_v) != int(fu.v_idx[col]):
                ok = False
                break
            self.joints.append((j, int(model.parents[j]), col, model.jointPlacements[j].homogeneous.copy(), axis))
        self.vectorised = ok

    def __call__(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(Hb (n, B, 4, 4), J6 (n, 6, 16))`` at joints Q (n, 16) (our column order)."""
        if not self.vectorised:
            return self._loop(Q)
        n = len(Q)
        C, S = np.cos(Q), np.sin(Q)
        oM: dict[int, np.ndarray] = {}
        J6 = np.empty((n, 6, NQ))
        for j, parent, col, place, axis in self.joints:
            M = np.broadcast_to(place, (n, 4, 4)) if parent == 0 else oM[parent] @ place
            c, s = C[:, col, None], S[:, col, None]
            a, b = ((1, 2), (2, 0), (0, 1))[axis]  # M @ R_axis(q): columns a, b rotate
            out = np.empty((n, 4, 4))
            Ma, Mb = M[:, :, a], M[:, :, b]
            out[:, :, a] = c * Ma + s * Mb
            out[:, :, b] = c * Mb - s * Ma
            out[:, :, axis] = M[:, :, axis]
            out[:, :, 3] = M[:, :, 3]
            oM[j] = out
            w = out[:, :3, axis]
            J6[:, 3:, col] = w
            p = out[:, :3, 3]  # velocity at the palm origin: p x w
            J6[:, 0, col] = p[:, 1] * w[:, 2] - p[:, 2] * w[:, 1]
            J6[:, 1, col] = p[:, 2] * w[:, 0] - p[:, 0] * w[:, 2]
            J6[:, 2, col] = p[:, 0] * w[:, 1] - p[:, 1] * w[:, 0]
        Hb = np.stack([oM[j] for j in self.bodies], axis=1)
        return Hb, J6

    def _loop(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fu = self.fu
        n = len(Q)
        Hb = np.empty((n, len(fu.refs), 4, 4))
        J6 = np.empty((n, 6, NQ))
        qp = fu.qp
        for i in range(n):
            if fu.identity:
                pin.computeJointJacobians(fu.model, fu.data, Q[i])
                J6[i] = fu.data.J
            else:
                qp[fu.q_idx] = Q[i]
                pin.computeJointJacobians(fu.model, fu.data, qp)
                J6[i] = fu.data.J[:, fu.v_idx]
            Hb[i] = [r.homogeneous for r in fu.refs]
        return Hb, J6

    @staticmethod
    def of(fu: _Fused) -> BatchKinematics:
        bk = getattr(fu, "_batch_kin", None)
        if bk is None:
            bk = BatchKinematics(fu)
            fu._batch_kin = bk  # type: ignore[attr-defined]  # noqa: SLF001
        return bk


# ---------------------------------------------------------------------------------------------------------------
# Batched palm-pose helpers


def _retract_palm_batch(Tp: np.ndarray, step: np.ndarray) -> np.ndarray:
    """:func:`~robopaint_studio.retarget.solver._retract_palm` over frames: ``R_p Exp(w)``, ``t + R_p v``."""
    v, w = step[:, NQ : NQ + 3], step[:, NQ + 3 :]
    th2 = np.einsum("ni,ni->n", w, w)
    small = th2 < 1e-16
    th = np.sqrt(np.where(small, 1.0, th2))
    a = np.where(small, 1.0 - th2 / 6.0, np.sin(th) / th)
    b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(th)) / np.where(small, 1.0, th2))
    K = np.zeros((len(w), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    E = _EYE3 + a[:, None, None] * K + b[:, None, None] * (K @ K)
    out = np.empty_like(Tp)
    R = Tp[:, :3, :3]
    out[:, :3, :3] = R @ E
    out[:, :3, 3] = Tp[:, :3, 3] + np.einsum("nij,nj->ni", R, v)
    out[:, 3] = (0.0, 0.0, 0.0, 1.0)
    return out


def _pose_reg_batch(
    Rp: np.ndarray, tp: np.ndarray, R_ref: np.ndarray, t_ref: np.ndarray, wt: np.ndarray, wr: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Squared pose regulariser ``wt |t - t_ref|^2 + wr |rot(R R_ref^T)|^2`` of palm poses over frames:
    (values (n,), g (n, 6), H_ww (n, 3, 3)) w.r.t. the palm twist (H_vv = 2 wt I); as ``solver._pose_reg``."""
    d = tp - t_ref
    M = Rp @ np.swapaxes(R_ref, 1, 2)
    r = 0.5 * np.stack([M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]], axis=1)
    vals = wt * np.einsum("ni,ni->n", d, d) + wr * np.einsum("ni,ni->n", r, r)
    h = 0.5 * (M[:, 0, 0] + M[:, 1, 1] + M[:, 2, 2])
    Jr = h[:, None, None] * _EYE3 - 0.5 * M
    RpT = np.swapaxes(Rp, 1, 2)
    g = np.empty((len(d), 6))
    g[:, :3] = np.einsum("nij,nj->ni", RpT, (2.0 * wt)[:, None] * d)
    g[:, 3:] = np.einsum("nij,nj->ni", RpT, (2.0 * wr)[:, None] * np.einsum("nji,nj->ni", Jr, r))
    JR = Jr @ Rp
    Hww = (2.0 * wr)[:, None, None] * (np.swapaxes(JR, 1, 2) @ JR)
    return vals, g, Hww


# ---------------------------------------------------------------------------------------------------------------
# The batched evaluation


class _Batch:
    """Per-episode, per-params constants: one row set for every frame (4 tips, 4 directions, then every pair
    active in any frame, sorted by body), per-frame targets (palm frame computed per evaluation) and
    coefficients (0 on a frame's inactive pairs: the same objective as the sequential solver's row subset)."""

    def __init__(self, inputs: EpisodeInputs, params: Any) -> None:
        prob = inputs.problem
        fu = _Fused.of(prob)
        pl = _plan(params, prob)
        self.fu, self.pl = fu, pl
        self.kin = BatchKinematics.of(fu)
        n = len(inputs)
        self.n = n
        T_meas = np.asarray(inputs.T_world_wrist, dtype=np.float64)
        self.T_meas = T_meas
        s = pl.scale
        c = T_meas[:, None, :3, 3]
        tip_pos = np.asarray(inputs.tip_pos, dtype=np.float64)
        if s != 1.0:
            tip_pos = c + s * (tip_pos - c)
        W = None
        if pl.tactile:
            W = pair_weights(inputs.pair_force, prob, params)
        act_any = np.flatnonzero((W > MIN_PAIR_WEIGHT).any(axis=0)) if W is not None else np.zeros(0, np.intp)
        rows = np.concatenate([np.arange(2 * N_TIPS), act_any + 2 * N_TIPS])
        perm = np.argsort(fu.body[rows], kind="stable")
        rows = rows[perm]
        body = fu.body[rows]
        self.R = len(rows)
        self.group = np.minimum(rows // N_TIPS, 2)
        self.local_h = fu.local_h[rows]
        self.ispt = self.local_h[:, 3].copy()
        self.eps2 = fu.eps[rows] ** 2
        B = len(fu.refs)
        self.B = B
        self.body_slices = [(int(b), np.flatnonzero(body == b)) for b in np.unique(body)]
        self.body_slices = [(b, slice(int(ix[0]), int(ix[-1]) + 1)) for b, ix in self.body_slices]
        self.mask = fu.mask4[:, 0, 0, :]  # (B, 22)
        # targets (n, R, 3) and coefficients (n, R)
        target = np.empty((n, self.R, 3))
        coef = np.zeros((n, self.R))
        canon = np.concatenate([tip_pos, np.asarray(inputs.tip_dir, dtype=np.float64)], axis=1)  # (n, 8, 3)
        is_base = rows < 2 * N_TIPS
        target[:, is_base] = canon[:, rows[is_base]]
        coef[:, is_base] = pl.coef8[rows[is_base]]
        if W is not None and len(act_any):
            pidx = rows[~is_base] - 2 * N_TIPS
            tac = np.asarray(inputs.pair_pos, dtype=np.float64)[:, pidx]
            if s != 1.0:
                tac = c + s * (tac - c)
            target[:, ~is_base] = tac
            w = W[:, pidx]
            coef[:, ~is_base] = np.where(w > MIN_PAIR_WEIGHT, w, 0.0) * pl.tac_scale
        self.target, self.coef = target, coef
        self.coef_eps = coef @ np.sqrt(self.eps2)
        # wrist prior target (palm pose) per frame
        T_off = getattr(pl, "T_off", None)
        T_pr = T_meas if T_off is None else T_meas @ T_off
        self.T_prior = T_pr
        self.R_prior = T_pr[:, :3, :3] @ _R_WRIST_PALM
        self.t_prior = T_pr[:, :3, 3].copy()
        self.lo, self.hi = fu.kin.lower, fu.kin.upper

    # ------------------------------------------------------------------------------------------------
    def objective(self, idx: np.ndarray, q: np.ndarray, Tp: np.ndarray, refs: tuple) -> dict:
        """FK, palm-frame residuals, smoothed objective (m,) and regularisers of frames ``idx`` at (q, Tp);
        ``refs`` = (q_prev (n, 16), Tp_prev (n, 4, 4), sm (n,)) the smoothness references (sm 0: none)."""
        pl = self.pl
        m = len(idx)
        if pl.hard:
            q_eff = q.copy()
            c3, slope_h = coupling_value_and_slope(q[:, J2_IDX])
            q_eff[:, J3_IDX] = c3
        else:
            q_eff, slope_h = q, None
        Hb, J6 = self.kin(q_eff)
        rho = np.empty((m, self.R, 4))
        for b, sl in self.body_slices:
            rho[:, sl] = np.matmul(self.local_h[sl], np.swapaxes(Hb[:, b], 1, 2))
        Rp, tp = Tp[:, :3, :3], Tp[:, :3, 3]
        tgt = np.matmul(self.target[idx], Rp) - self.ispt[None, :, None] * np.einsum("ni,nij->nj", tp, Rp)[:, None]
        r = rho[:, :, :3] - tgt
        rr = np.einsum("nri,nri->nr", r, r)
        sq = np.sqrt(rr + self.eps2)
        coef = self.coef[idx]
        f = np.einsum("nr,nr->n", coef, sq) - self.coef_eps[idx]
        # regularisers: g (m, 22), H diag of the joints (m, 16), wrist block (m, 6, 6), coupling off-diagonals
        g = np.zeros((m, NX))
        hd = np.full((m, NQ), 1e-12)
        Hw = np.zeros((m, 6, 6))
        v_prior = np.zeros(m)
        v_smooth = np.zeros(m)
        v_coup = np.zeros(m)
        if pl.wp > 0 or pl.wr > 0:
            v, gg, Hww = _pose_reg_batch(
                Rp, tp, self.R_prior[idx], self.t_prior[idx], np.full(m, pl.wp), np.full(m, pl.wr)
            )
            v_prior = v
            g[:, NQ:] += gg
            Hw[:, :3, :3] += (2.0 * pl.wp) * _EYE3
            Hw[:, 3:, 3:] += Hww
        q_prev, Tp_prev, sm_all = refs
        sm = sm_all[idx]
        if (sm > 0).any():
            Tpp = Tp_prev[idx]
            v, gg, Hww = _pose_reg_batch(Rp, tp, Tpp[:, :3, :3], Tpp[:, :3, 3], sm, sm)
            dq = q - q_prev[idx]
            v_smooth = sm * np.einsum("ni,ni->n", dq, dq) + v
            g[:, :NQ] += (2.0 * sm)[:, None] * dq
            hd += (2.0 * sm)[:, None]
            g[:, NQ:] += gg
            Hw[:, :3, :3] += (2.0 * sm)[:, None, None] * _EYE3
            Hw[:, 3:, 3:] += Hww
        off = None
        if pl.wc > 0:
            w2 = 2.0 * pl.wc
            c3, d = coupling_value_and_slope(q[:, J2_IDX])
            rc = q[:, J3_IDX] - c3
            v_coup = pl.wc * np.einsum("ni,ni->n", rc, rc)
            g[:, J2_IDX] -= w2 * d * rc
            g[:, J3_IDX] += w2 * rc
            hd[:, J2_IDX] += w2 * d * d
            hd[:, J3_IDX] += w2
            off = -w2 * d
        f = f + v_prior + v_smooth + v_coup
        return {
            "f": f, "rho": rho, "r": r, "rr": rr, "sq": sq, "coef": coef, "slope": slope_h, "J6": J6,
            "g": g, "hd": hd, "Hw": Hw, "off": off, "vals": (v_prior, v_smooth, v_coup),
        }  # fmt: skip

    def normal_equations(self, st: dict, sel: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """IRLS / Gauss-Newton (H (m, 22, 22), g (m, 22)) at evaluated states (``sel``: a subset of them)."""
        if sel is None:
            sel = slice(None)
        rho, r, sq, coef, J6 = st["rho"][sel], st["r"][sel], st["sq"][sel], st["coef"][sel], st["J6"][sel]
        m, B = len(rho), self.B
        wgtT = np.swapaxes(rho * (coef / sq)[:, :, None], 1, 2)  # (m, 4, R)
        Z = np.concatenate([rho, r], axis=2)  # (m, R, 7)
        Mo = np.zeros((m, B, 4, 7))  # per-body moments sum_rows omega rho_a [rho, r]_c (rows sorted by body)
        for b, sl in self.body_slices:
            Mo[:, b] = np.matmul(wgtT[:, :, sl], Z[:, sl])
        base = np.broadcast_to(_BASE_P, (m, 4, 3, NX)).copy()
        base[:, :3, :, :NQ] = np.matmul(EPS9, J6[:, 3:]).reshape(m, 3, 3, NQ)
        base[:, 3, :, :NQ] = J6[:, :3]
        G = base[:, None] * self.fu.mask4[None]  # (m, B, 4, 3, 22)
        if self.pl.hard:
            slope = st["slope"][sel]
            G[..., J2_IDX] += G[..., J3_IDX] * slope[:, None, None, None, :]
            G[..., J3_IDX] = 0.0
        Gf = G.reshape(m, B * 12, NX)
        KG = np.matmul(Mo[..., :4], G.reshape(m, B, 4, 3 * NX)).reshape(m, B * 12, NX)
        GfT = np.swapaxes(Gf, 1, 2)
        H = np.matmul(GfT, KG)
        g = np.matmul(GfT, Mo[..., 4:].reshape(m, B * 12, 1))[..., 0]
        g += st["g"][sel]
        di = np.arange(NQ)
        H[:, di, di] += st["hd"][sel]
        H[:, NQ:, NQ:] += st["Hw"][sel]
        if st["off"] is not None:
            off = st["off"][sel]
            H[:, J2_IDX, J3_IDX] += off
            H[:, J3_IDX, J2_IDX] += off
        return H, g

    def exact_values(self, st: dict) -> np.ndarray:
        """(m, 6) exact term values in ``_TERM_NAMES`` order at evaluated states."""
        cn = st["coef"] * np.sqrt(st["rr"])
        out = np.empty((len(cn), len(_TERM_NAMES)))
        for k in range(3):
            out[:, k] = cn[:, self.group == k].sum(axis=1)
        out[:, 3], out[:, 4], out[:, 5] = st["vals"]
        return out


def _solve_batch(
    bt: _Batch,
    idx: np.ndarray,
    q: np.ndarray,
    Tp: np.ndarray,
    refs: tuple,
    rel_tol: float,
    cancel: Any,
    max_it: int | None = None,
    abs_tol: float = ABS_TOL,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Levenberg-Marquardt on frames ``idx`` from (q (m, 16), Tp (m, 4, 4)), vectorised: the per-frame method
    of ``solver._solve_core`` (active set, damping, acceptance and stopping tests per frame); frames drop out
    of the batch as they converge. Returns (q, Tp, iterations, converged, H at the final point or None)."""
    pl = bt.pl
    m = len(idx)
    q, Tp = q.copy(), Tp.copy()
    st = bt.objective(idx, q, Tp, refs)
    f = st["f"].copy()
    H, g = bt.normal_equations(st)
    mu = np.full(m, pl.mu0)
    last_dec = np.zeros(m)
    its = np.zeros(m, dtype=np.int64)
    conv = np.zeros(m, dtype=bool)
    tol2 = pl.tol * pl.tol
    max_it = pl.max_it if max_it is None else min(int(max_it), pl.max_it)
    lo, hi = bt.lo, bt.hi
    lo_e, hi_e = lo + 1e-12, hi - 1e-12
    live = np.arange(m)  # positions (into idx) still iterating
    di = np.arange(NX)
    while len(live):
        if _is_cancelled(cancel):
            break
        run = its[live] < max_it
        live = live[run]
        if not len(live):
            break
        its[live] += 1
        ql, Hl, gl = q[live], H[live], g[live]
        gq = gl[:, :NQ]
        fixed = ((ql <= lo_e) & (gq > 0.0)) | ((ql >= hi_e) & (gq < 0.0))
        if pl.hard:
            fixed[:, J3_IDX] = True
        Hu, gf = Hl, gl
        if fixed.any():
            fx = np.concatenate([fixed, np.zeros((len(live), 6), dtype=bool)], axis=1)
            keep = ~fx
            Hu = Hl * (keep[:, :, None] & keep[:, None, :])
            Hu[:, di, di] = np.where(fx, 1.0, Hu[:, di, di])
            gf = np.where(fx, 0.0, gl)
        Hf = Hu.copy()
        Hf[:, di, di] *= (1.0 + mu[live])[:, None]
        try:
            sf = np.linalg.solve(Hf, gf[..., None])[..., 0]
        except np.linalg.LinAlgError:
            sf = np.stack([np.linalg.lstsq(a, b, rcond=None)[0] for a, b in zip(Hf, gf, strict=True)])
        pred = np.einsum("ni,ni->n", gf, sf) - 0.5 * np.einsum("ni,nij,nj->n", sf, Hu, sf)
        fl = f[live]
        done_pred = pred <= rel_tol * fl + abs_tol
        conv[live[done_pred]] = True
        go = ~done_pred
        live, sf, ql = live[go], sf[go], ql[go]
        if not len(live):
            break
        step = -sf
        q_new = np.minimum(np.maximum(ql + step[:, :NQ], lo), hi)
        if pl.hard:
            q_new[:, J3_IDX] = ql[:, J3_IDX]
        Tp_new = _retract_palm_batch(Tp[live], step)
        st_new = bt.objective(idx[live], q_new, Tp_new, refs)
        f_new = st_new["f"]
        acc = f_new <= f[live]
        # rejected: grow the damping
        rej = live[~acc]
        mu[rej] = np.maximum(mu[rej], 1e-6) * 8.0
        stuck = rej[mu[rej] > 1e8]
        conv[stuck] = True
        # accepted: move, test convergence, normal equations at the new point for those that go on
        a = live[acc]
        if len(a):
            decrease = f[a] - f_new[acc]
            q[a], Tp[a], f[a] = q_new[acc], Tp_new[acc], f_new[acc]
            tol_f = rel_tol * f[a] + abs_tol
            sa = step[acc]
            done = (
                (np.einsum("ni,ni->n", sa, sa) < tol2)
                | (decrease <= tol_f)
                | (decrease * decrease <= tol_f * last_dec[a])
            )
            conv[a[done]] = True
            on = ~done
            a_on = a[on]
            last_dec[a_on] = decrease[on]
            mu[a_on] = np.maximum(mu[a_on] * (1.0 / 3.0), 1e-12)
            if len(a_on):
                sub = np.flatnonzero(acc)[on]
                H[a_on], g[a_on] = bt.normal_equations(st_new, sub)
        live = np.sort(np.concatenate([a[~done] if len(a) else a, rej[mu[rej] <= 1e8]]))
    return q, Tp, its, conv, H


def _pose_change(q0: np.ndarray, T0: np.ndarray, q1: np.ndarray, T1: np.ndarray) -> np.ndarray:
    """Per-frame max of |dq| (rad), |dt| (m) and the rotation change (rad, first order)."""
    dq = np.abs(q1 - q0).max(axis=1)
    dt = np.abs(T1[:, :3, 3] - T0[:, :3, 3]).max(axis=1)
    M = T1[:, :3, :3] @ np.swapaxes(T0[:, :3, :3], 1, 2)
    dr = np.abs(np.stack([M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]], 1)).max(1) * 0.5
    return np.maximum(dq, np.maximum(dt, dr))


def solve_episode_batched(
    inputs: EpisodeInputs,
    params: Any,
    *,
    progress: Callable[[int, int], Any] | None = None,
    cancel: threading.Event | Callable[[], bool] | None = None,
    warm: EpisodeSolution | None = None,
    cache: SolutionCache | None = None,
    max_sweeps: int = 50,
    sweep_tol: float = 1e-5,
    rel_tol: float = BATCH_REL_TOL,
    propagate: bool = True,
    sweep_iterations: int = 4,
    abs_tol: float = ABS_TOL,
) -> EpisodeSolution:
    """Retarget every frame of ``inputs`` at once (see the module docstring); the result is that of
    :func:`~robopaint_studio.retarget.solver.solve_episode` (same fields, same per-frame losses).

    ``warm``: a solution of the same episode (any params; e.g. the previous slider value's) to start from;
    None: start from a sequential pass. ``progress(i, n)`` after every sweep (i: frames final so far, then n);
    ``cancel`` (Event or callable) is polled every iteration: when set, the longest prefix of frames that is
    final is returned with ``cancelled=True`` (frames after it zero / NaN, as the sequential solver leaves
    unsolved frames). ``cache``: as in ``solve_episode`` (default None: no caching). A frame is final when
    its neighbour moved by less than ``sweep_tol`` (rad / m) in the last sweep; ``max_sweeps`` bounds them.
    """
    ph = _params_hash(params)
    if cache is not None:
        hit = cache.get(inputs.key, ph)
        if hit is not None:
            if progress is not None:
                progress(hit.n_solved, len(inputs))
            return hit
    t0 = time.perf_counter()
    n = len(inputs)
    if n == 0:
        return solve_episode(inputs, params, progress=progress, cancel=cancel, cache=None)
    bt = _Batch(inputs, params)
    pl = bt.pl
    iters = np.zeros(n, dtype=np.int64)
    if warm is not None and warm.n_solved > 0:
        k = min(int(warm.n_solved), n)
        q = np.empty((n, NQ))
        T = np.empty((n, 4, 4))
        q[:k] = warm.q[:k]
        T[:k] = warm.T_world_wrist[:k]
        for i in range(k, n):  # unsolved tail: the last solved frame's joints and wrist correction
            q[i] = q[k - 1]
            Tm_prev = bt.T_meas[k - 1]
            T[i] = bt.T_meas[i] @ (np.linalg.inv(Tm_prev) @ T[k - 1])
        q = np.clip(q, bt.lo, bt.hi)
    else:
        seq = solve_episode(inputs, params, cancel=cancel, cache=None)
        if seq.cancelled:
            seq.params_hash = ph
            return seq
        q, T = seq.q.copy(), seq.T_world_wrist.copy()
        iters += seq.iterations
    if pl.hard:
        q[:, J3_IDX] = coupling_value_and_slope(q[:, J2_IDX])[0]
        q = np.clip(q, bt.lo, bt.hi)
    Tp = T @ T_WRIST_PALM
    sm = np.full(n, pl.smooth)
    sm[0] = 0.0
    conv = np.zeros(n, dtype=bool)
    dirty = np.ones(n, dtype=bool)
    H_last = np.tile(np.eye(NX), (n, 1, 1))
    cancelled = False
    for _sweep in range(max_sweeps):
        if _is_cancelled(cancel):
            cancelled = True
            break
        idx = np.flatnonzero(dirty)
        if not len(idx):
            break
        q_ref = np.empty_like(q)
        q_ref[1:] = q[:-1]
        q_ref[0] = q[0]
        Tp_ref = np.empty_like(Tp)
        Tp_ref[1:] = Tp[:-1]
        Tp_ref[0] = Tp[0]
        refs = (q_ref, Tp_ref, sm)
        qn, Tpn, its, cv, Hn = _solve_batch(bt, idx, q[idx], Tp[idx], refs, rel_tol, cancel, sweep_iterations, abs_tol)
        if _is_cancelled(cancel):
            cancelled = True
            break
        q_old, Tp_old = q.copy(), Tp.copy()
        q[idx], Tp[idx] = qn, Tpn
        H_last[idx] = Hn
        iters[idx] += its
        conv[idx] = cv
        if pl.smooth > 0 and n > 1 and propagate:
            _propagate(q, Tp, q_old, Tp_old, H_last, pl.smooth, bt)
        change = _pose_change(q_old, Tp_old, q, Tp)
        # frames before the first dirty one are final (nothing upstream of them moves again)
        moved = change > sweep_tol
        dirty = np.zeros(n, dtype=bool)
        if pl.smooth > 0:
            dirty[1:] = moved[:-1]
        dirty[idx[~cv]] = True  # stopped by sweep_iterations: go on next sweep (with fresh neighbours)
        if progress is not None:
            progress(_prefix(~dirty), n)
    n_solved = n
    if cancelled:
        n_solved = _prefix(~dirty)
    elif dirty.any():  # out of sweeps: a frame whose neighbour still moved did not converge
        conv &= ~dirty
    # losses at the final solution with its final neighbours (exactly the sequential solver's report)
    q_ref = np.concatenate([q[:1], q[:-1]])
    Tp_ref = np.concatenate([Tp[:1], Tp[:-1]])
    st = bt.objective(np.arange(n), q, Tp, (q_ref, Tp_ref, sm))
    vals = bt.exact_values(st)
    if pl.hard:
        q = q.copy()
        q[:, J3_IDX] = coupling_value_and_slope(q[:, J2_IDX])[0]
    Ts = Tp @ _T_PALM_WRIST
    losses = {k: vals[:, i].copy() for i, k in enumerate(_TERM_NAMES)}
    losses["total"] = vals.sum(axis=1)
    if n_solved < n:
        q[n_solved:] = 0.0
        Ts[n_solved:] = np.eye(4)
        for v in losses.values():
            v[n_solved:] = np.nan
        iters[n_solved:] = 0
        conv[n_solved:] = False
    if progress is not None:
        progress(n_solved, n)
    out = EpisodeSolution(
        inputs.key, ph, q, Ts, losses, iters, conv, n_solved, cancelled, bt.T_meas.copy(), time.perf_counter() - t0
    )
    if cache is not None and not cancelled:
        cache.put(out)
    return out


def _tangent(q0: np.ndarray, Tp0: np.ndarray, q1: np.ndarray, Tp1: np.ndarray) -> np.ndarray:
    """(n, 22) the change from (q0, Tp0) to (q1, Tp1) in the solver's coordinates (joints, palm twist; the
    rotation to first order)."""
    d = np.empty((len(q0), NX))
    d[:, :NQ] = q1 - q0
    R0T = np.swapaxes(Tp0[:, :3, :3], 1, 2)
    d[:, NQ : NQ + 3] = np.einsum("nij,nj->ni", R0T, Tp1[:, :3, 3] - Tp0[:, :3, 3])
    M = R0T @ Tp1[:, :3, :3]
    d[:, NQ + 3 :] = 0.5 * np.stack([M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]], 1)
    return d


def _propagate(
    q: np.ndarray, Tp: np.ndarray, q_old: np.ndarray, Tp_old: np.ndarray, H: np.ndarray, sm: float, bt: _Batch
) -> None:
    """Carry this sweep's changes down the chain, in place: frame t was solved given the old x_{t-1}; to
    first order its optimum moves by ``A_t D_{t-1}`` when x_{t-1} moves by D_{t-1} (``A_t = H_t^-1 C_t``,
    C_t the smoothness term's cross-derivative ``2 sm diag(I, R_t^T R_{t-1}, R_t^T R_{t-1})``), and
    ``D_t = d_t + A_t D_{t-1}`` with d_t the frame's own change this sweep: one forward scan of 22 x 22
    products. Joints are clipped to their bounds afterwards; the next sweep's LM re-solves every moved frame."""
    n = len(q)
    d = _tangent(q_old, Tp_old, q, Tp)
    K = np.swapaxes(Tp[1:, :3, :3], 1, 2) @ Tp[:-1, :3, :3]
    C = np.zeros((n - 1, NX, NX))
    di = np.arange(NQ)
    C[:, di, di] = 2.0 * sm
    C[:, NQ : NQ + 3, NQ : NQ + 3] = 2.0 * sm * K
    C[:, NQ + 3 :, NQ + 3 :] = 2.0 * sm * K
    try:
        A = np.linalg.solve(H[1:], C)
    except np.linalg.LinAlgError:
        return
    if bt.pl.hard:
        A[:, J3_IDX] = 0.0
    corr = np.zeros((n, NX))
    D = d[0]
    At = list(A)
    dl = list(d)
    for t in range(1, n):
        c = At[t - 1] @ D
        corr[t] = c
        D = dl[t] + c
    q += corr[:, :NQ]
    np.clip(q, bt.lo, bt.hi, out=q)
    Tp[:] = _retract_palm_batch(Tp, corr)


def _prefix(mask: np.ndarray) -> int:
    """Length of the leading run of True."""
    bad = np.flatnonzero(~mask)
    return int(bad[0]) if len(bad) else len(mask)
