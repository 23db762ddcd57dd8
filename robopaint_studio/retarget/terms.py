"""The terms of the per-frame retargeting objective, mink-style: each a small object that carries its own
weight(s) and returns its residual and Jacobian w.r.t. ``x = [q (16), v (3), w (3)]`` (see
:mod:`robopaint_studio.retarget.frame_state` for the wrist twist (v, w)); the solver only sums them.

Objective minimised (per frame t)::

    L(x) = L_kin + L_tac + L_reg

    L_kin = 1/N sum_i ( lambda_pos |p_i^glove - p_i^dex(x)| + lambda_dir |d_i^glove - d_i^dex(x)| )     N = 4
    L_tac = tactile_weight * 1/M sum_j w_j |g_j - p_{NN(j)}^dex(x)|,  w_j = force_weight(F_j; k, F0) * c_j
    L_reg = wrist_prior_pos |t - t_prior|^2 + wrist_prior_rot |rot(R R_prior^T)|^2   T_prior = T_meas @ T_offset
          + smoothness (|q - q_{t-1}|^2 + |t - t_{t-1}|^2 + |rot(R R_{t-1}^T)|^2)
          + coupling sum_fingers (q3 - c(q2))^2                       (coupling_mode "soft")

    rot(M) = vee((M - M^T) / 2) = sin(angle) * axis: the rotation vector to first order (the regularised
    rotations are small), exact Jacobian without trigonometry (see ``frame_state.pose_residual``).

- L_kin and L_tac use norms, not squared norms, as in the paper ("robust" terms here). The solver minimises
  them with iteratively reweighted Gauss-Newton (IRLS): each norm |r| is smoothed to sqrt(|r|^2 + eps^2) - eps
  (eps: :data:`EPS_POS` = 0.1 mm for positions, :data:`EPS_DIR` = 1e-3 for unit-vector differences) and
  majorised at the current iterate by |r + J dx|^2 / (2 sqrt(|r|^2 + eps^2)); Levenberg-Marquardt accepts
  only steps that lower the smoothed objective. The losses reported (:class:`TermResult.value`) are the
  paper's exact, unsmoothed norms.
- N = 4 matched fingertips (the glove's little finger has no counterpart). M = the number of distinct glove
  taxels in the correspondence (the paper's 1/M over glove taxels), fixed per correspondence: pairs whose w_j
  is negligible (<= :data:`MIN_PAIR_WEIGHT`) are dropped from the solve but still count in M, so L_tac does
  not jump as contacts come and go. c_j is the correspondence's per-pair weight.
- The regularisers are squared norms (weight x |r|^2): smooth at their minimum, which is what a prior and a
  temporal smoother want (an L1-type smoother would freeze a joint whose fingertip gain per radian is below
  its weight). Joint limits are hard bounds handled by the solver, not a term.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robopaint_studio.retarget.frame_state import (
    J2_IDX,
    J3_IDX,
    NQ,
    NX,
    FrameState,
    coupling_scalar,
    coupling_value_and_slope,
    pose_residual,
)

__all__ = [
    "EPS_DIR",
    "EPS_POS",
    "MIN_PAIR_WEIGHT",
    "RobustPointTerm",
    "RobustRows",
    "CouplingTerm",
    "FrameTargets",
    "SmoothnessTerm",
    "TactileTerm",
    "Term",
    "TermResult",
    "TipDirectionTerm",
    "TipPositionTerm",
    "WristPriorTerm",
]

EPS_POS = 1e-4
EPS_DIR = 1e-3
MIN_PAIR_WEIGHT = 1e-3
N_TIPS = 4


@dataclass
class FrameTargets:
    """One frame's data for the terms (world frame): the (hand-scaled) glove fingertip targets ``tip_pos`` /
    ``tip_dir`` (4, 3); the active tactile pairs' glove taxel positions ``tac_pos`` (P, 3) and weights
    ``tac_w`` (P,) (force weight x correspondence weight), whose DexH13 taxels are rows 4.. of the state's
    point set; ``tac_norm`` = M; the measured wrist ``T_meas``; the previous frame's solution ``q_prev`` /
    ``T_prev`` (None: no smoothness)."""

    tip_pos: np.ndarray
    tip_dir: np.ndarray
    tac_pos: np.ndarray
    tac_w: np.ndarray
    tac_norm: float
    T_meas: np.ndarray
    q_prev: np.ndarray | None = None
    T_prev: np.ndarray | None = None


@dataclass
class TermResult:
    """A term's residual groups ``r`` (g, k) with Jacobian ``J`` (g, k, 22) and per-group weights ``coef`` (g,).
    ``robust``: the term's value is sum coef |r_g| (smoothed by ``eps`` inside the solver), else
    sum coef |r_g|^2."""

    name: str
    r: np.ndarray
    J: np.ndarray
    coef: np.ndarray
    robust: bool
    eps: float = 0.0
    rr: np.ndarray = field(default=None)  # type: ignore[assignment]  # |r_g|^2, filled on demand

    def sqnorms(self) -> np.ndarray:
        if self.rr is None:
            self.rr = np.einsum("gk,gk->g", self.r, self.r)
        return self.rr

    @property
    def value(self) -> float:
        """The term's exact contribution to L (norms unsmoothed)."""
        rr = self.sqnorms()
        return float(self.coef @ (np.sqrt(rr) if self.robust else rr))

    @property
    def smoothed_value(self) -> float:
        """The contribution the solver minimises (norms smoothed by eps)."""
        rr = self.sqnorms()
        if not self.robust:
            return float(self.coef @ rr)
        return float(self.coef @ (np.sqrt(rr + self.eps * self.eps) - self.eps))


class Term:
    """Base class: ``compute(state, targets) -> TermResult | None`` (None: inactive this frame), and
    ``accumulate``, which adds the term's IRLS / Gauss-Newton normal equations to (H, g) and returns
    (smoothed value, exact value). The generic ``accumulate`` goes through ``compute``; terms with sparse
    Jacobians override it (same numbers, fewer array operations)."""

    name = "term"

    def compute(self, st: FrameState, tg: FrameTargets) -> TermResult | None:  # pragma: no cover
        raise NotImplementedError

    def accumulate(self, st: FrameState, tg: FrameTargets, H: np.ndarray, g: np.ndarray) -> tuple[float, float] | None:
        res = self.compute(st, tg)
        if res is None:
            return None
        return accumulate_result(res, H, g)


def accumulate_result(res: TermResult, H: np.ndarray, g: np.ndarray) -> tuple[float, float]:
    """Add one term's normal equations: robust groups weighted coef / sqrt(|r|^2 + eps^2) (IRLS), squared
    groups 2 coef; returns (smoothed value, exact value)."""
    rr = res.sqnorms()
    if res.robust:
        n = np.sqrt(rr)
        s = np.sqrt(rr + res.eps * res.eps)
        f = float(res.coef @ (s - res.eps))
        exact = float(res.coef @ n)
        omega = res.coef / s
    else:
        f = exact = float(res.coef @ rr)
        omega = 2.0 * res.coef
    sw = np.sqrt(omega)
    A = (res.J * sw[:, None, None]).reshape(-1, NX)
    b = (res.r * sw[:, None]).reshape(-1)
    H += A.T @ A
    g += A.T @ b
    return f, exact


_DIAG = np.arange(NX) * (NX + 1)


def _add_pose_block(T: np.ndarray, T_ref: np.ndarray, wp2: float, wr2: float, H: np.ndarray, g: np.ndarray) -> float:
    """Add (wp2/2) |t - t_ref|^2 + (wr2/2) |rot(R R_ref^T)|^2 to the wrist block of (H, g) (Gauss-Newton) in
    scalar code; returns the value. Same numbers as ``pose_residual`` + generic accumulation."""
    A = T.tolist()
    Bm = T_ref.tolist()
    dt = [A[0][3] - Bm[0][3], A[1][3] - Bm[1][3], A[2][3] - Bm[2][3]]
    M = [[A[i][0] * Bm[j][0] + A[i][1] * Bm[j][1] + A[i][2] * Bm[j][2] for j in range(3)] for i in range(3)]
    r = [0.5 * (M[2][1] - M[1][2]), 0.5 * (M[0][2] - M[2][0]), 0.5 * (M[1][0] - M[0][1])]
    h = 0.5 * (M[0][0] + M[1][1] + M[2][2])
    Jr = [[(h if i == j else 0.0) - 0.5 * M[i][j] for j in range(3)] for i in range(3)]
    blk = np.zeros((6, 6))
    blk[0, 0] = blk[1, 1] = blk[2, 2] = wp2
    blk[3:, 3:] = [
        [wr2 * (Jr[0][i] * Jr[0][j] + Jr[1][i] * Jr[1][j] + Jr[2][i] * Jr[2][j]) for j in range(3)] for i in range(3)
    ]
    H[NQ:, NQ:] += blk
    g[NQ:] += [
        wp2 * dt[0], wp2 * dt[1], wp2 * dt[2],
        *(wr2 * (r[0] * Jr[0][j] + r[1] * Jr[1][j] + r[2] * Jr[2][j]) for j in range(3)),
    ]  # fmt: skip
    return 0.5 * (wp2 * (dt[0] ** 2 + dt[1] ** 2 + dt[2] ** 2) + wr2 * (r[0] ** 2 + r[1] ** 2 + r[2] ** 2))


class RobustPointTerm(Term):
    """A norm term over rows of the state's stacked keypoints ``FrameState.P`` (positions, then directions):
    value = sum_rows coef_row |P_row - target_row|. Subclasses say which rows, targets and coefficients."""

    eps = EPS_POS

    def rows(self, n_points: int, n_dirs: int) -> slice:  # pragma: no cover
        raise NotImplementedError

    def targets(self, tg: FrameTargets) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def coefs(self, tg: FrameTargets) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def active(self, tg: FrameTargets) -> bool:
        return self.weight > 0  # type: ignore[attr-defined]

    def compute(self, st: FrameState, tg: FrameTargets) -> TermResult | None:
        if not self.active(tg):
            return None
        sl = self.rows(st.n_points, st.n_dirs)
        return TermResult(self.name, st.P[sl] - self.targets(tg), st.J[sl], self.coefs(tg), True, self.eps)


class TipPositionTerm(RobustPointTerm):
    """lambda_pos / N * sum_i |p_i^glove - p_i^dex| over the 4 matched fingertips (metres)."""

    name = "tip_position"

    def __init__(self, lambda_pos: float) -> None:
        self.weight = float(lambda_pos)
        self._coef = np.full(N_TIPS, self.weight / N_TIPS)

    def rows(self, n_points: int, n_dirs: int) -> slice:
        return slice(0, N_TIPS)

    def targets(self, tg: FrameTargets) -> np.ndarray:
        return tg.tip_pos

    def coefs(self, tg: FrameTargets) -> np.ndarray:
        return self._coef


class TipDirectionTerm(RobustPointTerm):
    """lambda_dir / N * sum_i |d_i^glove - d_i^dex| (unit pointing vectors)."""

    name = "tip_direction"
    eps = EPS_DIR

    def __init__(self, lambda_dir: float) -> None:
        self.weight = float(lambda_dir)
        self._coef = np.full(N_TIPS, self.weight / N_TIPS)

    def rows(self, n_points: int, n_dirs: int) -> slice:
        return slice(n_points, n_points + n_dirs)

    def targets(self, tg: FrameTargets) -> np.ndarray:
        return tg.tip_dir

    def coefs(self, tg: FrameTargets) -> np.ndarray:
        return self._coef


class TactileTerm(RobustPointTerm):
    """tactile_weight / M * sum_j w_j |g_j - p_NN(j)^dex| over the frame's active pairs (metres)."""

    name = "tactile"

    def __init__(self, tactile_weight: float) -> None:
        self.weight = float(tactile_weight)

    def active(self, tg: FrameTargets) -> bool:
        return self.weight > 0 and len(tg.tac_w) > 0

    def rows(self, n_points: int, n_dirs: int) -> slice:
        return slice(N_TIPS, n_points)

    def targets(self, tg: FrameTargets) -> np.ndarray:
        return tg.tac_pos

    def coefs(self, tg: FrameTargets) -> np.ndarray:
        return tg.tac_w * (self.weight / max(tg.tac_norm, 1.0))


class RobustRows:
    """The robust terms of one frame fused into one block over all rows of ``FrameState.P`` (one IRLS
    reweighting and one normal-equation product per iteration instead of one per term): per-row targets,
    coefficients (0 on rows of inactive terms) and eps, fixed for the frame."""

    def __init__(self, terms: list[Term], tg: FrameTargets, n_points: int, n_dirs: int) -> None:
        n = n_points + n_dirs
        self.target = np.zeros((n, 3))
        self.coef = np.zeros(n)
        self.eps = np.full(n, EPS_POS)
        self.slices: list[tuple[str, slice]] = []
        for t in terms:
            if isinstance(t, RobustPointTerm) and t.active(tg):
                sl = t.rows(n_points, n_dirs)
                self.target[sl] = t.targets(tg)
                self.coef[sl] = t.coefs(tg)
                self.eps[sl] = t.eps
                self.slices.append((t.name, sl))
        self.eps2 = self.eps * self.eps
        self.coef_eps = float(self.coef @ self.eps)

    def accumulate(self, st: FrameState, H: np.ndarray, g: np.ndarray, layout: object) -> tuple[float, np.ndarray]:
        """Add the fused robust rows' IRLS normal equations from per-body moments (see
        :class:`~robopaint_studio.retarget.frame_state.FrameState`); returns (smoothed value, residuals)."""
        r = st.P - self.target
        rr = np.einsum("ij,ij->i", r, r)
        s = np.sqrt(rr + self.eps2)
        f = float(self.coef @ s) - self.coef_eps
        rho = st.rho
        Z = np.concatenate([rho, r], axis=1)  # (n, 7): moments of rho rho^T and rho r^T at once
        Z2 = (rho * (self.coef / s)[:, None])[:, :, None] * Z[:, None, :]  # omega rho_a [rho, r]_c
        oh = layout.onehot_t  # type: ignore[attr-defined]
        M = (oh @ Z2.reshape(len(r), 28)).reshape(-1, 4, 7)
        B = len(M)
        G = st.G
        Gf = G.reshape(B * 12, NX)
        KG = np.matmul(M[:, :, :4], G.reshape(B, 4, 3 * NX)).reshape(B * 12, NX)
        H += Gf.T @ KG
        g += Gf.T @ M[:, :, 4:].reshape(-1)
        return f, r

    def values(self, r: np.ndarray) -> dict[str, float]:
        """Each fused term's exact (unsmoothed) value from the residuals returned by :meth:`accumulate`."""
        cn = self.coef * np.sqrt(np.einsum("ij,ij->i", r, r))
        return {name: float(cn[sl].sum()) for name, sl in self.slices}


class WristPriorTerm(Term):
    """wrist_prior_pos |t - t_prior|^2 + wrist_prior_rot |rot(R R_prior^T)|^2 (metres, radians), T_prior =
    T_meas @ T_offset (the glove-wrist -> robot-wrist offset; T_meas when None)."""

    name = "wrist_prior"

    def __init__(self, pos: float, rot: float, T_offset: np.ndarray | None = None) -> None:
        self.pos, self.rot = float(pos), float(rot)
        self._coef = np.array([self.pos, self.rot])
        #: glove-wrist -> robot-wrist offset: the prior's target is T_meas @ T_offset (None: T_meas)
        self.T_offset = None if T_offset is None else np.asarray(T_offset, dtype=np.float64)

    def target(self, tg: FrameTargets) -> np.ndarray:
        return tg.T_meas if self.T_offset is None else tg.T_meas @ self.T_offset

    def compute(self, st: FrameState, tg: FrameTargets) -> TermResult | None:
        if self.pos <= 0 and self.rot <= 0:
            return None
        dt, phi, Jl = pose_residual(st.T_world_wrist, self.target(tg))
        J = np.zeros((2, 3, NX))
        J[0, :, NQ : NQ + 3] = np.eye(3)
        J[1, :, NQ + 3 :] = Jl
        return TermResult(self.name, np.stack([dt, phi]), J, self._coef, False)

    def accumulate(self, st: FrameState, tg: FrameTargets, H: np.ndarray, g: np.ndarray) -> tuple[float, float] | None:
        if self.pos <= 0 and self.rot <= 0:
            return None
        f = _add_pose_block(st.T_world_wrist, self.target(tg), 2.0 * self.pos, 2.0 * self.rot, H, g)
        return f, f


class SmoothnessTerm(Term):
    """smoothness (|q - q_prev|^2 + |t - t_prev|^2 + |rot(R R_prev^T)|^2) to the previous frame's solution."""

    name = "smoothness"

    def __init__(self, smoothness: float) -> None:
        self.weight = float(smoothness)
        self._coef = np.array([self.weight])

    def compute(self, st: FrameState, tg: FrameTargets) -> TermResult | None:
        if self.weight <= 0 or tg.q_prev is None or tg.T_prev is None:
            return None
        dt, phi, Jl = pose_residual(st.T_world_wrist, tg.T_prev)
        r = np.concatenate([st.q - tg.q_prev, dt, phi])[None]
        J = np.zeros((1, NX, NX))
        J[0, : NQ + 3, : NQ + 3] = np.eye(NQ + 3)
        J[0, NQ + 3 :, NQ + 3 :] = Jl
        return TermResult(self.name, r, J, self._coef, False)

    def accumulate(self, st: FrameState, tg: FrameTargets, H: np.ndarray, g: np.ndarray) -> tuple[float, float] | None:
        if self.weight <= 0 or tg.q_prev is None or tg.T_prev is None:
            return None
        w2 = 2.0 * self.weight
        dq = st.q - tg.q_prev
        H.flat[_DIAG[:NQ]] += w2
        g[:NQ] += w2 * dq
        f = self.weight * float(dq @ dq) + _add_pose_block(st.T_world_wrist, tg.T_prev, w2, w2, H, g)
        return f, f


class CouplingTerm(Term):
    """coupling * sum_fingers (q3 - coupled_joint3(q2))^2 (radians): the vendor linkage, soft."""

    name = "coupling"

    def __init__(self, weight: float) -> None:
        self.weight = float(weight)
        self._coef = np.full(4, self.weight)
        self._rows = np.arange(4)

    def compute(self, st: FrameState, tg: FrameTargets) -> TermResult | None:
        if self.weight <= 0:
            return None
        c3, slope = coupling_value_and_slope(st.q[J2_IDX])
        r = (st.q[J3_IDX] - c3)[:, None]
        J = np.zeros((4, 1, NX))
        J[self._rows, 0, J3_IDX] = 1.0
        J[self._rows, 0, J2_IDX] = -slope
        return TermResult(self.name, r, J, self._coef, False)

    def accumulate(self, st: FrameState, tg: FrameTargets, H: np.ndarray, g: np.ndarray) -> tuple[float, float] | None:
        if self.weight <= 0:
            return None
        w2 = 2.0 * self.weight
        q = st.q.tolist()
        f = 0.0
        for j2 in (2, 6, 10, 14):
            c3, d = coupling_scalar(q[j2])
            r = q[j2 + 1] - c3
            f += r * r
            # J row: +1 at joint_3, -d at joint_2
            H[j2 + 1, j2 + 1] += w2
            H[j2, j2] += w2 * d * d
            H[j2, j2 + 1] -= w2 * d
            H[j2 + 1, j2] -= w2 * d
            g[j2 + 1] += w2 * r
            g[j2] -= w2 * d * r
        f *= self.weight
        return f, f


def terms_from_params(params: object, side: str = "right") -> list[Term]:
    """The objective's terms for a :class:`~robopaint_studio.retarget.params.RetargetParams` (any object with
    its field names) and hand ``side`` (which way the wrist offset is mirrored)."""
    p = params
    T_off = p.T_wrist_offset(side) if getattr(p, "has_wrist_offset", False) else None  # type: ignore[attr-defined]
    terms: list[Term] = [
        TipPositionTerm(p.lambda_pos),  # type: ignore[attr-defined]
        TipDirectionTerm(p.lambda_dir),  # type: ignore[attr-defined]
        TactileTerm(p.tactile_weight),  # type: ignore[attr-defined]
        WristPriorTerm(p.wrist_prior_pos, p.wrist_prior_rot, T_off),  # type: ignore[attr-defined]
        SmoothnessTerm(p.smoothness),  # type: ignore[attr-defined]
    ]
    if getattr(p, "coupling_mode", "off") == "soft":
        terms.append(CouplingTerm(p.coupling))  # type: ignore[attr-defined]
    return terms
