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
the IRLS normal equations and the regularisers in one pass, and :func:`~robopaint_studio.retarget.lm_step.lm_step`
takes each damped, bounded step.

A :class:`FrameSolver` holds the per-problem constants (:class:`~robopaint_studio.retarget.solve_plan.FrameRows`)
and the plan of the last parameters it saw (:class:`~robopaint_studio.retarget.solve_plan.SolvePlan`); like
its problem's pinocchio ``Data``, it serves one thread at a time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robopaint_studio.models.dexh13 import J2_IDX, J3_IDX, NQ, NX, T_WRIST_PALM, coupling_value_and_slope
from robopaint_studio.models.hand_kinematics import PALM_AT_WRIST, R_WRIST_PALM
from robopaint_studio.retarget import kernels
from robopaint_studio.retarget.kernels import MIN_PAIR_WEIGHT, N_TIPS, TERM_NAMES
from robopaint_studio.retarget.lm_step import lm_step
from robopaint_studio.retarget.object_hulls import objects_within
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.penetration_term import penetration_term
from robopaint_studio.retarget.problem import FrameInputs, RetargetProblem, pair_weights
from robopaint_studio.retarget.solve_plan import FrameRows, SolvePlan, prior_target

__all__ = [
    "ABS_TOL",
    "EXTRAPOLATE",
    "REL_TOL",
    "FrameSolution",
    "FrameSolver",
    "ObjectiveEvaluation",
    "solve_frame",
]

#: relative decrease of the objective below which a warm-started frame counts as converged (besides
#: ``tolerance``; a cold start uses 1 % of it)
REL_TOL = 1e-2
#: absolute decrease of the objective below which a frame counts as converged (0.04 mm of one fingertip at
#: lambda_pos = 1)
ABS_TOL = 1e-8
#: the objective's term count (its ``values`` length)
N_TERMS = len(TERM_NAMES)
#: how far (m) from the measured wrist the hand's collision surface can reach: objects farther away get no
#: penetration term in the frame (the DexH13 spans ~0.24 m from its wrist; the solve moves the wrist a few cm)
HAND_REACH = 0.35
#: warm start at q_{t-1} + (q_{t-1} - q_{t-2}) (constant joint velocity) rather than q_{t-1}
EXTRAPOLATE = True

if not PALM_AT_WRIST:  # pragma: no cover - the DexH13 palm frame is the wrist frame rotated
    raise ImportError("the solver assumes the palm origin is the wrist origin (T_WRIST_PALM translation 0)")
_T_PALM_WRIST = np.linalg.inv(T_WRIST_PALM)
_T_PALM_WRIST.setflags(write=False)
#: a frame's objective: (q (16,), palm pose (4, 4), H out (22, 22), g out (22,), term values out (6,)) -> f
ObjectiveFn = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], float]
#: the (unused) joint_3 slopes handed to the kernel without hard coupling; never written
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


class FrameSolver:
    """The per-frame solver of one problem: its :class:`FrameRows` and the :class:`SolvePlan` of the last
    parameters seen. One solver (its problem's pinocchio data) serves one thread at a time."""

    def __init__(self, problem: RetargetProblem) -> None:
        self.problem = problem
        self.rows = FrameRows(problem)
        self._plan: SolvePlan | None = None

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
        q0, T0, q_prev, T_prev = _warm_start(self.rows.lo, self.rows.hi, T_meas, warm_start, pl.hard)
        if warm_start is None and pl.T_off is not None:
            T0 = prior_target(pl, T_meas)  # a cold start at the offset wrist
        rel_tol = REL_TOL if warm_start is not None else REL_TOL * 1e-2  # a cold start has far to go
        q, T, values, it, conv = self._solve_core(pl, inputs, w, q0, T0, q_prev, T_prev, rel_tol)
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
        objective = self._objective(pl, inputs, w, np.asarray(q, dtype=np.float64), q_prev, T_prev)
        H, g, vals = np.empty((NX, NX)), np.empty(NX), np.empty(N_TERMS)
        f = objective(np.asarray(q, dtype=np.float64), np.asarray(T_world_wrist) @ T_WRIST_PALM, H, g, vals)
        return ObjectiveEvaluation(float(f), H, g, dict(zip(TERM_NAMES, vals.tolist(), strict=True)))

    # ------------------------------------------------------------------------------------------------
    def _objective(
        self,
        pl: SolvePlan,
        inputs: FrameInputs,
        w: np.ndarray | None,
        q0: np.ndarray,
        q_prev: np.ndarray | None,
        T_prev: np.ndarray | None,
    ) -> ObjectiveFn:
        """The frame's objective as a closure ``(q, palm pose Tp, H, g, vals) -> f`` over its rows, targets,
        regulariser references and nearby objects: FK at (q, Tp), :func:`kernels.evaluate` and
        :func:`penetration_term`."""
        tip_pos, tip_dir, pair_pos = inputs.tip_pos, inputs.tip_dir, inputs.pair_pos
        T_meas = np.asarray(inputs.T_world_wrist, dtype=np.float64)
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
        fr = self.rows
        if active is None:
            R = fr.base_rows
            src = np.empty((2 * N_TIPS, 3))
            coef = pl.coef8.take(R.perm)
        else:
            # active pairs exist only with pair weights, and those only for inputs with pair targets
            assert w is not None and pair_pos is not None
            R = fr.rows(active)
            src = np.empty((2 * N_TIPS + len(pair_pos), 3))
            src[2 * N_TIPS :] = pair_pos
            if s != 1.0:
                src[2 * N_TIPS :] -= c
                src[2 * N_TIPS :] *= s
                src[2 * N_TIPS :] += c
            coef = np.concatenate([pl.coef8, w * pl.tac_scale]).take(R.src)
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
        # sm > 0 only with both references given (the `is not None` tests just tell the type checker so)
        if sm > 0 and T_prev is not None:
            reg_t[1] = T_prev[:3, 3]
            reg_R[1] = T_prev[:3, :3] @ R_WRIST_PALM
            reg_w[1] = sm, sm
        else:
            reg_R[1] = reg_R[0]
        q_ref = q_prev if sm > 0 and q_prev is not None else q0
        hard, wc = pl.hard, pl.wc
        model, data, identity, refs = fr.model, fr.data, fr.identity, R.refs
        qp, q_idx, v_idx = fr.qp, fr.q_idx, fr.v_idx
        cJJ = pin.computeJointJacobians
        evaluate = kernels.evaluate
        rows = (R.row_body, R.local_h, coef, R.eps2, tgt, R.group, R.anc)
        hulls, T_ow = inputs.hulls, inputs.T_object_world
        near = None
        if pl.pen_w > 0 and hulls is not None and T_ow is not None:
            near = objects_within(hulls, T_ow, T_meas[:3, 3], HAND_REACH + pl.pen_margin)
            if not near.any():
                near = None
        all_refs = fr.refs
        pen = near is not None and hulls is not None
        if pen:  # the term's constant arguments of this frame
            assert hulls is not None and T_ow is not None and near is not None
            pen_points = (fr.collision_body, fr.collision_local, fr.anc)
            pen_objects = (T_ow, near, hulls.planes, hulls.piece_planes, hulls.object_pieces, hulls.piece_spheres,
                           hulls.object_spheres)  # fmt: skip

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
            f = evaluate(Hb, J6, *rows, Tp, q, slope, hard, reg_t, reg_R, reg_w, q_ref, sm, wc, H, g, vals)
            if pen:
                Hb_all = np.array([r.homogeneous for r in all_refs])
                f += penetration_term(
                    Hb_all, J6, *pen_points, slope, hard, Tp, *pen_objects, pl.pen_w, pl.pen_margin, H, g, vals
                )
            return f

        return objective

    def _solve_core(
        self,
        pl: SolvePlan,
        inputs: FrameInputs,
        w: np.ndarray | None,
        q: np.ndarray,
        T: np.ndarray,
        q_prev: np.ndarray | None,
        T_prev: np.ndarray | None,
        rel_tol: float,
    ) -> tuple[np.ndarray, np.ndarray, list[float], int, bool]:
        """Levenberg-Marquardt on one frame from (q, T_world_wrist); returns (q, T_world_wrist, exact term values
        in ``TERM_NAMES`` order, iterations, converged)."""
        objective = self._objective(pl, inputs, w, q, q_prev, T_prev)
        hard = pl.hard
        q = q.copy()
        Tp = T @ T_WRIST_PALM
        H, g, vals = np.empty((NX, NX)), np.empty(NX), np.empty(N_TERMS)
        f = objective(q, Tp, H, g, vals)
        H2, g2, vals2 = np.empty((NX, NX)), np.empty(NX), np.empty(N_TERMS)
        q_new, Tp_new = np.empty(NQ), np.empty((4, 4))
        lo, hi = self.rows.lo, self.rows.hi
        mu = pl.mu0
        tol2 = pl.tol * pl.tol
        max_it = pl.max_it
        step_ = lm_step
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
