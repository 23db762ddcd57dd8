"""The constants of the per-frame solve, built once and owned by a
:class:`~robopaint_studio.retarget.frame_solver.FrameSolver`: :class:`FrameRows` (per problem: every
candidate row of the objective, its body, and references to pinocchio's placements), :class:`RowSet` (the
kernel arrays of one frame's active rows) and :class:`SolvePlan` (per parameters).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from robopaint_studio.models.dexh13 import NQ
from robopaint_studio.retarget.kernels import EPS_DIR, EPS_POS, N_TIPS
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.problem import RetargetProblem

__all__ = ["FrameRows", "RowSet", "SolvePlan", "prior_target"]


class RowSet:
    """The kernel arrays of one row set (4 tips, 4 directions, then the active pairs), restricted to the
    bodies those rows sit on and sorted by body: ``perm`` (n,) the canonical row of each sorted row among the
    8 tip rows, ``src`` the canonical row (0..7 tips and directions, 8 + pair) of each sorted row, ``group``
    (n,) its term (0 tips, 1 directions, 2 tactile), ``refs`` pinocchio's placements of the used bodies,
    ``row_body`` (n,) each row's used body, ``anc`` (B, 4) the ancestor joint columns of each used body (-1
    padded), ``local_h`` (n, 4) homogeneous local coordinates, ``eps2`` (n,) the smoothing of each norm."""

    __slots__ = ("n", "B", "perm", "src", "group", "refs", "row_body", "anc", "local_h", "eps2")

    def __init__(self, frame_rows: FrameRows, rows: np.ndarray) -> None:
        fr = frame_rows
        perm = np.argsort(fr.body[rows], kind="stable")
        self.perm = perm
        rows = rows[perm]
        self.src = rows
        used, inv = np.unique(fr.body[rows], return_inverse=True)
        self.n, self.B = len(rows), len(used)
        self.group = np.minimum(rows // N_TIPS, 2).astype(np.int64)
        self.refs = [fr.refs[int(b)] for b in used]
        self.row_body = inv.astype(np.int64)
        self.anc = fr.anc[used]
        self.local_h = np.ascontiguousarray(fr.local_h[rows])
        self.eps2 = fr.eps[rows] ** 2


class SolvePlan:
    """The parameter-dependent constants of the per-frame solve of one problem (built once per params)."""

    __slots__ = (
        "params", "coef8", "tac_scale", "tactile", "smooth", "wp", "wr", "wc", "hard", "scale",
        "mu0", "tol", "max_it", "T_off", "pen_w", "pen_margin",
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
        self.pen_w, self.pen_margin = float(params.penetration_weight), float(params.penetration_margin)
        #: T_gloveWrist_robotWrist of the problem's side (None: identity): the wrist prior's target is
        #: T_meas @ T_off (see :func:`prior_target`)
        self.T_off = (
            np.asarray(params.T_wrist_offset(problem.side), dtype=np.float64) if params.has_wrist_offset else None
        )


def prior_target(plan: SolvePlan, T_meas: np.ndarray) -> np.ndarray:
    """The wrist prior's target of a frame: the measured wrist ``T_meas`` (4, 4) composed with the plan's
    glove-wrist -> robot-wrist offset (``T_meas`` itself when there is none)."""
    return T_meas if plan.T_off is None else T_meas @ plan.T_off


class FrameRows:
    """Per-problem constants of the per-frame evaluation: every candidate row (the 4 fingertips, their 4
    pointing directions, then every correspondence pair's DexH13 taxel) with its body and homogeneous local
    coordinates (w = 1 points, 0 directions), each body's ancestor joints, and references to pinocchio's joint
    placements in the problem's ``Data`` (read after each ``computeJointJacobians``, never looked up again).
    Row sets are kept by their active pairs (contacts persist over many frames)."""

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
        #: the penetration term's points: every collision surface sample, its body (an index of ``refs``)
        self.collision_body = np.ascontiguousarray(kin.collision_points.body, dtype=np.int64)
        self.collision_local = np.ascontiguousarray(kin.collision_points.local, dtype=np.float64)
        self.q_idx, self.v_idx = kin.pin_q_index, kin.pin_v_index
        self.qp = np.zeros(kin.model.nq)
        self.lo, self.hi = kin.lower, kin.upper
        #: the row set of a frame without active pairs
        self.base_rows = RowSet(self, np.arange(2 * N_TIPS))
        self._rows: OrderedDict[bytes, RowSet] = OrderedDict()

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
