"""The per-frame solve: Levenberg-Marquardt on the objective of :mod:`~robopaint_studio.retarget.kernels`.

    solver = FrameSolver(problem)                        # per-problem constants, owned by the caller
    sol    = solver.solve(inputs.frame(i), params, warm_start=previous)

Method (per frame): LM over ``x = [q (16), palm twist (6)]`` with the norm terms handled by IRLS (each
iteration re-weights them by 1 / sqrt(|r|^2 + eps^2)). One FK + Jacobian evaluation per iteration serves both
the acceptance test of the last step and the next step's normal equations (22 x 22, Marquardt damping
``damping * diag(H)``; a step that raises the objective is rejected and the damping grown). Joint limits are
hard: a projected Newton active set (a joint at a bound whose gradient pushes outward is held there and
removed from the system), then the step is clipped to the box. This costs one extra 22 x 22 solve at most,
where a QP per iteration would cost a dense QP solve; bounds are active only in a minority of frames.

Warm start: the previous frame's joints (extrapolated at constant joint velocity), and its wrist correction
relative to the measured wrist carried over to this frame's measurement (a cold start: the wrist prior's
target, :func:`prior_target`). Stops when the update's norm falls below ``tolerance`` or the objective's
relative decrease does, or when the next decrease extrapolated from the last two (IRLS converges linearly)
does, or after ``iterations``.

Evaluation: one pinocchio ``computeJointJacobians`` per trial point (pinocchio stays the kinematics: ours or
a vendor URDF), then :func:`kernels.evaluate` builds every row's residual in the palm frame, the objective,
the IRLS normal equations and the regularisers in one pass, and :func:`kernels.lm_step` takes each damped,
bounded step.

A :class:`FrameSolver` holds the per-problem constants (every candidate row, its body, pinocchio placement
references) and the plan of the last parameters it saw (:class:`SolvePlan`); like its problem's pinocchio
``Data``, it serves one thread at a time.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robopaint_studio.models.dexh13 import J2_IDX, J3_IDX, NQ, NX, T_WRIST_PALM, coupling_value_and_slope
from robopaint_studio.models.hand_kinematics import PALM_AT_WRIST, R_WRIST_PALM
from robopaint_studio.retarget import kernels
from robopaint_studio.retarget.kernels import EPS_DIR, EPS_POS, MIN_PAIR_WEIGHT, N_TIPS, TERM_NAMES
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.problem import FrameInputs, RetargetProblem, pair_weights

__all__ = [
    "ABS_TOL",
    "EXTRAPOLATE",
    "REL_TOL",
    "FrameSolution",
    "FrameSolver",
    "ObjectiveEvaluation",
    "RowSet",
    "SolvePlan",
    "prior_target",
    "solve_frame",
]

#: relative decrease of the objective below which a warm-started frame counts as converged (besides
#: ``tolerance``; a cold start uses 1 % of it)
REL_TOL = 1e-2
#: absolute decrease of the objective below which a frame counts as converged (0.04 mm of one fingertip at
#: lambda_pos = 1)
ABS_TOL = 1e-8
#: warm start at q_{t-1} + (q_{t-1} - q_{t-2}) (constant joint velocity) rather than q_{t-1}
EXTRAPOLATE = True

if not PALM_AT_WRIST:  # pragma: no cover - the DexH13 palm frame is the wrist frame rotated
    raise ImportError("the solver assumes the palm origin is the wrist origin (T_WRIST_PALM translation 0)")
_T_PALM_WRIST = np.linalg.inv(T_WRIST_PALM)
_NO_SLOPE = np.zeros(4)


@dataclass
class FrameSolution:
    """One frame's result: joints ``q`` (16,), robot wrist ``T_world_wrist`` (4, 4), the term values at the
    solution (``losses``: exact paper norms for the kinematic/tactile terms, see
    :mod:`~robopaint_studio.retarget.kernels`; ``"total"`` their sum), ``iterations``, ``converged``.
    ``T_measured`` is the measured wrist of the frame (used to warm-start the next one)."""

    q: np.ndarray
    T_world_wrist: np.ndarray
    losses: dict[str, float]
    iterations: int
    converged: bool
    T_measured: np.ndarray | None = None
    #: q minus the warm start's q (the joint velocity per frame), used to extrapolate the next warm start
    q_step: np.ndarray | None = None


@dataclass(frozen=True)
class ObjectiveEvaluation:
    """The objective at one point (:meth:`FrameSolver.evaluate`): the smoothed value ``f``, the IRLS normal
    equations ``H`` (22, 22) and gradient ``g`` (22,) w.r.t. ``[q, palm twist in palm axes]``, and the exact
    term values ``values`` by name (:data:`~robopaint_studio.retarget.kernels.TERM_NAMES`)."""

    f: float
    H: np.ndarray
    g: np.ndarray
    values: dict[str, float]


class RowSet:
    """The kernel arrays of one row set (4 tips, 4 directions, then the active pairs), restricted to the
    bodies those rows sit on and sorted by body: ``perm`` (n,) the canonical row of each sorted row among the
    8 tip rows, ``src`` the canonical row (0..7 tips and directions, 8 + pair) of each sorted row, ``group``
    (n,) its term (0 tips, 1 directions, 2 tactile), ``refs`` pinocchio's placements of the used bodies,
    ``row_body`` (n,) each row's used body, ``anc`` (B, 4) the ancestor joint columns of each used body (-1
    padded), ``local_h`` (n, 4) homogeneous local coordinates, ``eps2`` (n,) the smoothing of each norm."""

    __slots__ = ("n", "B", "perm", "src", "group", "refs", "row_body", "anc", "local_h", "eps2")

    def __init__(self, solver: FrameSolver, rows: np.ndarray) -> None:
        perm = np.argsort(solver.body[rows], kind="stable")
        self.perm = perm
        rows = rows[perm]
        self.src = rows
        used, inv = np.unique(solver.body[rows], return_inverse=True)
        self.n, self.B = len(rows), len(used)
        self.group = np.minimum(rows // N_TIPS, 2).astype(np.int64)
        self.refs = [solver.refs[int(b)] for b in used]
        self.row_body = inv.astype(np.int64)
        self.anc = solver.anc[used]
        self.local_h = np.ascontiguousarray(solver.local_h[rows])
        self.eps2 = solver.eps[rows] ** 2


class SolvePlan:
    """The parameter-dependent constants of the per-frame solve of one problem (built once per params)."""

    __slots__ = (
        "params", "coef8", "tac_scale", "tactile", "smooth", "wp", "wr", "wc", "hard", "scale",
        "mu0", "tol", "max_it", "T_off",
    )  # fmt: skip

    def __init__(self, params: RetargetParams, problem: RetargetProblem) -> None:
        self.params = params
        lp, ld = float(params.lambda_pos), float(params.lambda_dir)
        #: coefficients of the 4 tip rows then the 4 direction rows (lambda / N)
        self.coef8 = np.concatenate([np.full(N_TIPS, lp / N_TIPS), np.full(N_TIPS, ld / N_TIPS)])
        tw = float(params.tactile_weight)
        self.tactile = tw > 0 and len(problem.glove_flat) > 0
        #: tactile_weight / M
        self.tac_scale = tw / max(problem.tactile_norm, 1.0)
        self.smooth = float(params.smoothness)
        self.wp, self.wr = float(params.wrist_prior_pos), float(params.wrist_prior_rot)
        self.wc = float(params.coupling) if params.coupling_mode == "soft" else 0.0
        self.hard = params.coupling_mode == "hard"
        self.scale = float(params.hand_scale)
        self.mu0 = float(params.damping)
        self.tol = float(params.tolerance)
        self.max_it = int(params.iterations)
        #: T_gloveWrist_robotWrist of the problem's side (None: identity): the wrist prior's target is
        #: T_meas @ T_off (see :func:`prior_target`)
        self.T_off = (
            np.asarray(params.T_wrist_offset(problem.side), dtype=np.float64) if params.has_wrist_offset else None
        )


def prior_target(plan: SolvePlan, T_meas: np.ndarray) -> np.ndarray:
    """The wrist prior's target of a frame: the measured wrist ``T_meas`` (4, 4) composed with the plan's
    glove-wrist -> robot-wrist offset (``T_meas`` itself when there is none)."""
    return T_meas if plan.T_off is None else T_meas @ plan.T_off


class FrameSolver:
    """Per-problem constants of the per-frame solve: every candidate row (the 4 fingertips, their 4 pointing
    directions, then every correspondence pair's DexH13 taxel) with its body and homogeneous local coordinates
    (w = 1 points, 0 directions), each body's ancestor joints, and references to pinocchio's joint placements
    (read after each ``computeJointJacobians``, never looked up again). Row sets are kept by their active
    pairs (contacts persist over many frames), the plan of the last parameters seen is kept too. One solver
    (its problem's pinocchio data) serves one thread at a time."""

    def __init__(self, problem: RetargetProblem) -> None:
        kin = problem.kin
        self.problem = problem
        self.model, self.data = kin.model, kin.data
        self.identity = kin.identity_order
        self.refs = [kin.data.oMi[j] for j in kin.body_joint_ids]
        sets = [kin.tips, kin.tip_dirs, problem.pair_points]
        self.body = np.concatenate([s.body for s in sets]).astype(np.intp)
        n_all = len(self.body)
        local_h = np.zeros((n_all, 4))
        local_h[:, :3] = np.concatenate([s.local for s in sets])
        local_h[:N_TIPS, 3] = 1.0
        local_h[2 * N_TIPS :, 3] = 1.0
        self.local_h = local_h
        eps = np.full(n_all, EPS_POS)
        eps[N_TIPS : 2 * N_TIPS] = EPS_DIR
        self.eps = eps
        #: (B, 4) the ancestor joint columns of every body, -1 padded (a finger chain has at most 4)
        self.anc = np.full((len(kin.body_joint_ids), 4), -1, dtype=np.int64)
        for b, m in enumerate(kin.body_mask[:, :NQ]):
            cols = np.flatnonzero(m)
            if len(cols) > 4:
                raise ValueError("the solver's kernels take at most 4 joints between the palm and a tactile link")
            self.anc[b, : len(cols)] = cols
        self.q_idx, self.v_idx = kin.pin_q_index, kin.pin_v_index
        self.qp = np.zeros(kin.model.nq)
        self.lo, self.hi = kin.lower, kin.upper
        self.base_rows = RowSet(self, np.arange(2 * N_TIPS))
        self._rows: OrderedDict[bytes, RowSet] = OrderedDict()
        self._plan: SolvePlan | None = None

    def rows(self, active: np.ndarray) -> RowSet:
        """The row set of the 8 tip rows and the pairs ``active`` (kept: the last 512 sets)."""
        key = active.tobytes()
        r = self._rows.get(key)
        if r is None:
            r = RowSet(self, np.concatenate([np.arange(2 * N_TIPS), active + 2 * N_TIPS]))
            self._rows[key] = r
            if len(self._rows) > 512:
                self._rows.popitem(last=False)
        return r

    def plan(self, params: RetargetParams) -> SolvePlan:
        """The plan of ``params`` (the last one is kept: a slider drag re-solves with the same params)."""
        p = self._plan
        if p is not None and (p.params is params or p.params == params):
            return p
        p = SolvePlan(params, self.problem)
        self._plan = p
        return p

    # ------------------------------------------------------------------------------------------------
    def solve(
        self, inputs: FrameInputs, params: RetargetParams, *, warm_start: FrameSolution | None = None
    ) -> FrameSolution:
        """Retarget one frame of this solver's problem.

        ``warm_start``: the solution of the previous frame (t - 1): the initial guess (its joints; its wrist
        correction applied to this frame's measured wrist) and the smoothness term's reference. None: joints at
        0 (clipped to the limits), the wrist prior's target, no smoothness.
        """
        pl = self.plan(params)
        T_meas = np.asarray(inputs.T_world_wrist, dtype=np.float64)
        w = None
        if pl.tactile:
            w = inputs.pair_w if inputs.pair_w is not None else pair_weights(inputs.pair_force, self.problem, params)
        q0, T0, q_prev, T_prev = _warm_start(self.lo, self.hi, T_meas, warm_start, pl.hard)
        if warm_start is None and pl.T_off is not None:
            T0 = prior_target(pl, T_meas)  # a cold start at the offset wrist
        rel_tol = REL_TOL if warm_start is not None else REL_TOL * 1e-2  # a cold start has far to go
        q, T, values, it, conv = self._solve_core(
            pl, inputs.tip_pos, inputs.tip_dir, inputs.pair_pos, w, T_meas, q0, T0, q_prev, T_prev, rel_tol
        )
        q_step = None if q_prev is None else q - q_prev
        losses = dict(zip(TERM_NAMES, values, strict=True))
        losses["total"] = float(sum(values))
        return FrameSolution(q, T, losses, it, conv, T_meas, q_step)

    def evaluate(
        self,
        params: RetargetParams,
        inputs: FrameInputs,
        q: np.ndarray,
        T_world_wrist: np.ndarray,
        *,
        pair_w: np.ndarray | None = None,
        q_prev: np.ndarray | None = None,
        T_prev: np.ndarray | None = None,
    ) -> ObjectiveEvaluation:
        """The objective the solve minimises for ``inputs`` at (q, T_world_wrist), with pair weights
        ``pair_w`` (None: from the frame's forces) and the smoothness reference (``q_prev``, ``T_prev``; None:
        no smoothness): what one LM iteration sees (for tests and diagnostics)."""
        pl = self.plan(params)
        w = None
        if pl.tactile:
            w = pair_w if pair_w is not None else pair_weights(inputs.pair_force, self.problem, params)
        objective = self._objective(
            pl, inputs.tip_pos, inputs.tip_dir, inputs.pair_pos, w,
            np.asarray(inputs.T_world_wrist, dtype=np.float64), np.asarray(q, dtype=np.float64), q_prev, T_prev,
        )  # fmt: skip
        H, g, vals = np.empty((NX, NX)), np.empty(NX), np.empty(6)
        f = objective(np.asarray(q, dtype=np.float64), np.asarray(T_world_wrist) @ T_WRIST_PALM, H, g, vals)
        return ObjectiveEvaluation(float(f), H, g, dict(zip(TERM_NAMES, vals.tolist(), strict=True)))

    # ------------------------------------------------------------------------------------------------
    def _objective(
        self,
        pl: SolvePlan,
        tip_pos: np.ndarray,
        tip_dir: np.ndarray,
        pair_pos: np.ndarray | None,
        w: np.ndarray | None,
        T_meas: np.ndarray,
        q0: np.ndarray,
        q_prev: np.ndarray | None,
        T_prev: np.ndarray | None,
    ):  # noqa: ANN202 - a closure of the frame's constants, (q, Tp, H, g, vals) -> f
        """The frame's objective as a closure ``(q, palm pose Tp, H, g, vals) -> f`` over its rows, targets
        and regulariser references: FK at (q, Tp) and :func:`kernels.evaluate`."""
        s = pl.scale
        c = T_meas[:3, 3]
        if s != 1.0:
            tip_pos = c + s * (tip_pos - c)
        # -- rows of this frame: 4 tips, 4 directions, then the active pairs (sorted by body)
        active = None
        if pl.tactile and w is not None:
            active = np.flatnonzero(w > MIN_PAIR_WEIGHT)
            if not len(active):
                active = None
        if active is None:
            R = self.base_rows
            src = np.empty((2 * N_TIPS, 3))
            coef = pl.coef8.take(R.perm)
        else:
            R = self.rows(active)
            src = np.empty((2 * N_TIPS + len(pair_pos), 3))  # type: ignore[arg-type]
            src[2 * N_TIPS :] = pair_pos
            if s != 1.0:
                src[2 * N_TIPS :] -= c
                src[2 * N_TIPS :] *= s
                src[2 * N_TIPS :] += c
            coef = np.concatenate([pl.coef8, w * pl.tac_scale]).take(R.src)  # type: ignore[operator]
        src[:N_TIPS] = tip_pos
        src[N_TIPS : 2 * N_TIPS] = tip_dir
        tgt = src.take(R.src, axis=0)
        # -- regularisers: [wrist prior, wrist smoothness] palm-pose references (weight 0: off)
        sm = pl.smooth if q_prev is not None and T_prev is not None else 0.0
        reg_t = np.zeros((2, 3))
        reg_R = np.empty((2, 3, 3))
        reg_w = np.zeros((2, 2))
        T_pr = prior_target(pl, T_meas)
        reg_t[0] = T_pr[:3, 3]
        reg_R[0] = T_pr[:3, :3] @ R_WRIST_PALM
        reg_w[0] = pl.wp, pl.wr
        if sm > 0:
            reg_t[1] = T_prev[:3, 3]  # type: ignore[index]
            reg_R[1] = T_prev[:3, :3] @ R_WRIST_PALM  # type: ignore[index]
            reg_w[1] = sm, sm
        else:
            reg_R[1] = reg_R[0]
        q_ref = q_prev if sm > 0 else q0
        hard, wc = pl.hard, pl.wc
        model, data, identity, refs = self.model, self.data, self.identity, R.refs
        qp, q_idx, v_idx = self.qp, self.q_idx, self.v_idx
        cJJ = pin.computeJointJacobians
        evaluate = kernels.evaluate
        rows = (R.row_body, R.local_h, coef, R.eps2, tgt, R.group, R.anc)

        def objective(q: np.ndarray, Tp: np.ndarray, H: np.ndarray, g: np.ndarray, vals: np.ndarray) -> float:
            """FK at (q, palm pose Tp) and the kernel's objective, normal equations and term values."""
            if hard:
                q_eff = q.copy()
                slope = np.empty(4)
                kernels.apply_coupling(q, q_eff, slope)
            else:
                q_eff, slope = q, _NO_SLOPE
            if identity:
                cJJ(model, data, q_eff)
                J6 = data.J
            else:
                qp[q_idx] = q_eff
                cJJ(model, data, qp)
                J6 = data.J[:, v_idx]
            Hb = np.array([r.homogeneous for r in refs])  # palm-frame body placements
            return evaluate(Hb, J6, *rows, Tp, q, slope, hard, reg_t, reg_R, reg_w, q_ref, sm, wc, H, g, vals)

        return objective

    def _solve_core(
        self,
        pl: SolvePlan,
        tip_pos: np.ndarray,
        tip_dir: np.ndarray,
        pair_pos: np.ndarray | None,
        w: np.ndarray | None,
        T_meas: np.ndarray,
        q: np.ndarray,
        T: np.ndarray,
        q_prev: np.ndarray | None,
        T_prev: np.ndarray | None,
        rel_tol: float,
    ) -> tuple[np.ndarray, np.ndarray, list[float], int, bool]:
        """Levenberg-Marquardt on one frame from (q, T_world_wrist); returns (q, T_world_wrist, exact term values
        in ``TERM_NAMES`` order, iterations, converged)."""
        objective = self._objective(pl, tip_pos, tip_dir, pair_pos, w, T_meas, q, q_prev, T_prev)
        hard = pl.hard
        q = q.copy()
        Tp = T @ T_WRIST_PALM
        H, g, vals = np.empty((NX, NX)), np.empty(NX), np.empty(6)
        f = objective(q, Tp, H, g, vals)
        H2, g2, vals2 = np.empty((NX, NX)), np.empty(NX), np.empty(6)
        q_new, Tp_new = np.empty(NQ), np.empty((4, 4))
        lo, hi = self.lo, self.hi
        mu = pl.mu0
        tol2 = pl.tol * pl.tol
        max_it = pl.max_it
        step_ = kernels.lm_step
        converged = False
        it = 0
        last_dec = 0.0
        while it < max_it:
            it += 1
            pred, ssq = step_(H, g, mu, q, Tp, lo, hi, hard, q_new, Tp_new)
            # predicted decrease of the (undamped) model too small: converged without evaluating the step
            if pred <= rel_tol * f + ABS_TOL:
                converged = True
                break
            f_new = objective(q_new, Tp_new, H2, g2, vals2)
            if f_new <= f:
                decrease = f - f_new
                q, q_new, Tp, Tp_new, H, H2, g, g2, vals, vals2 = q_new, q, Tp_new, Tp, H2, H, g2, g, vals2, vals
                f = f_new
                tol_f = rel_tol * f + ABS_TOL
                # converged: a tiny step or decrease, or (IRLS converges linearly) the next decrease extrapolated
                # from the last two, dec_k^2 / dec_(k-1), below the tolerance: skips a step the predicted-decrease
                # test would have refused
                if ssq < tol2 or decrease <= tol_f or decrease * decrease <= tol_f * last_dec:
                    converged = True
                    break
                last_dec = decrease
                mu = max(mu * (1.0 / 3.0), 1e-12)
            else:
                mu = max(mu, 1e-6) * 8.0
                if mu > 1e8:  # no descent left: stationary to working precision
                    converged = True
                    break
        if hard:
            q[J3_IDX] = coupling_value_and_slope(q[J2_IDX])[0]
        return q, Tp @ _T_PALM_WRIST, vals.tolist(), it, converged


def _warm_start(
    lo: np.ndarray, hi: np.ndarray, T_meas: np.ndarray, warm: FrameSolution | None, hard: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(q0, T0, q_prev, T_prev) of a frame from the previous frame's solution (None: a cold start)."""
    if warm is not None:
        q_prev = np.asarray(warm.q, dtype=np.float64)
        q = q_prev + warm.q_step if (warm.q_step is not None and EXTRAPOLATE) else q_prev
        q = np.minimum(np.maximum(q, lo), hi)  # np.clip's Python wrapper costs more than the two ufuncs
        T_prev = np.asarray(warm.T_world_wrist, dtype=np.float64)
        T = _carry_wrist(T_prev, warm.T_measured, T_meas)
    else:
        q = np.clip(np.zeros(NQ), lo, hi)
        T = T_meas.copy()
        T_prev = None
        q_prev = None
    if hard:
        q[J3_IDX] = coupling_value_and_slope(q[J2_IDX])[0]
        q = np.clip(q, lo, hi)
    return q, T, q_prev, T_prev


def _carry_wrist(T_prev: np.ndarray, Tm_prev: np.ndarray | None, T_meas: np.ndarray) -> np.ndarray:
    """The previous frame's wrist correction ``T_meas_prev^-1 T_prev`` carried over to this measurement."""
    if Tm_prev is None:
        return T_prev.copy()
    Y = T_prev[:3].copy()  # [R_prev | t_prev - t_meas_prev]
    Y[:, 3] -= Tm_prev[:3, 3]
    T = np.empty((4, 4))
    np.matmul(T_meas[:3, :3], Tm_prev[:3, :3].T @ Y, out=T[:3])  # R_meas R_meas_prev^T [R_prev | dt]
    T[:3, 3] += T_meas[:3, 3]
    T[3] = (0.0, 0.0, 0.0, 1.0)
    return T


def solve_frame(
    inputs: FrameInputs,
    params: RetargetParams,
    *,
    warm_start: FrameSolution | None = None,
    solver: FrameSolver | None = None,
) -> FrameSolution:
    """Retarget one frame (see :meth:`FrameSolver.solve`). ``solver``: a :class:`FrameSolver` of
    ``inputs.problem`` to reuse across frames (None: one built for this call)."""
    if solver is None:
        solver = FrameSolver(inputs.problem)
    elif solver.problem is not inputs.problem:
        raise ValueError("solve_frame: the solver was built for another problem")
    return solver.solve(inputs, params, warm_start=warm_start)
