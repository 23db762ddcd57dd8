"""A slow, plain-NumPy transcription of the retargeting objective documented at the top of
:mod:`robopaint_studio.retarget.kernels`, in the kernel's frames (unknowns ``[q (16), palm twist (v, w) in
palm axes]``), term by term with explicit residuals and Jacobians. The tests hold the compiled kernel to it
(value, gradient, normal equations, term values) and hold both to finite differences; nothing in the package
uses it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from robopaint_studio.models.dexh13 import J2_IDX, J3_IDX, NQ, NX, T_WRIST_PALM, coupling_value_and_slope
from robopaint_studio.models.hand_kinematics import HandKinematics, PointSet
from robopaint_studio.retarget.frame_solver import HAND_REACH
from robopaint_studio.retarget.kernels import EPS_DIR, EPS_POS, MIN_PAIR_WEIGHT, N_TIPS, TERM_NAMES
from robopaint_studio.retarget.object_hulls import objects_within
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.problem import FrameInputs, RetargetProblem

_T_PALM_WRIST = np.linalg.inv(T_WRIST_PALM)


def retract(q: np.ndarray, T_world_wrist: np.ndarray, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q + dx[:16], the wrist moved by the palm twist dx[16:22] = (v, w) in palm axes: R_p Exp(w), t_p + R_p v)."""
    Tp = T_world_wrist @ T_WRIST_PALM
    out = np.eye(4)
    out[:3, :3] = Tp[:3, :3] @ Rotation.from_rotvec(dx[NQ + 3 :]).as_matrix()
    out[:3, 3] = Tp[:3, 3] + Tp[:3, :3] @ dx[NQ : NQ + 3]
    return q + dx[:NQ], out @ _T_PALM_WRIST


def keypoints(
    kin: HandKinematics, q: np.ndarray, T_world_wrist: np.ndarray, rows: PointSet, is_point: np.ndarray, hard: bool
) -> tuple[np.ndarray, np.ndarray]:
    """World positions (points, ``is_point`` 1) or directions (0) of ``rows`` at (q, wrist), (n, 3), and their
    Jacobians (n, 3, 22) w.r.t. [q, palm twist]; with ``hard``, joint_3 = c(joint_2) (chain rule into joint_2's
    column, joint_3's column 0)."""
    q_eff = q.copy()
    slope = np.zeros(4)
    if hard:
        q_eff[J3_IDX], slope = coupling_value_and_slope(q[J2_IDX])
    Hb, J6 = kin.update(q_eff, kin.body_joint_ids)
    Tp = T_world_wrist @ T_WRIST_PALM
    Rp = Tp[:3, :3]
    n = len(rows)
    Hr = Hb[rows.body]
    p = np.einsum("nij,nj->ni", Hr[:, :3, :3], rows.local) + is_point[:, None] * Hr[:, :3, 3]  # palm frame
    P = p @ Rp.T + is_point[:, None] * Tp[:3, 3]
    J = np.zeros((n, 3, NX))
    moved = kin.body_mask[rows.body]
    for k in range(NQ):
        dp = is_point[:, None] * J6[:3, k] + np.cross(J6[3:, k], p)
        J[:, :, k] = (dp @ Rp.T) * moved[:, k, None]
    J[:, :, NQ : NQ + 3] = is_point[:, None, None] * Rp
    for j, e in enumerate(np.eye(3)):
        J[:, :, NQ + 3 + j] = np.cross(e, p) @ Rp.T
    if hard:
        J[..., J2_IDX] += J[..., J3_IDX] * slope
        J[..., J3_IDX] = 0.0
    return P, J


@dataclass
class Term:
    """One term at one point: residual groups ``r`` (m, k), Jacobians ``J`` (m, k, 22), weights ``coef`` (m,);
    ``eps`` (m,) the smoothing of a norm term (value sum coef |r|), None for a squared term (sum coef |r|^2)."""

    name: str
    r: np.ndarray
    J: np.ndarray
    coef: np.ndarray
    eps: np.ndarray | None

    @property
    def value(self) -> float:
        rr = np.einsum("mk,mk->m", self.r, self.r)
        return float(self.coef @ (np.sqrt(rr) if self.eps is not None else rr))

    def accumulate(self, H: np.ndarray, g: np.ndarray) -> float:
        """Add the IRLS (norm) / Gauss-Newton (squared) normal equations; return the smoothed value."""
        rr = np.einsum("mk,mk->m", self.r, self.r)
        if self.eps is not None:
            s = np.sqrt(rr + self.eps**2)
            omega, f = self.coef / s, float(self.coef @ (s - self.eps))
        else:
            omega, f = 2.0 * self.coef, float(self.coef @ rr)
        H += np.einsum("m,mki,mkj->ij", omega, self.J, self.J)
        g += np.einsum("m,mki,mk->i", omega, self.J, self.r)
        return f


def _pose_terms(Tp: np.ndarray, T_ref_wrist: np.ndarray, wt: float, wr: float) -> tuple[Term, Term]:
    """|t - t_ref|^2 and |rot(R_p R_ref,p^T)|^2 (world axes) with their Jacobians w.r.t. the palm twist."""
    Rp = Tp[:3, :3]
    T_ref = T_ref_wrist @ T_WRIST_PALM
    M = Rp @ T_ref[:3, :3].T
    r = 0.5 * np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
    Jr = 0.5 * (np.trace(M) * np.eye(3) - M)  # d r / d (world angular velocity); omega_world = R_p w
    Jt = np.zeros((1, 3, NX))
    Jt[0, :, NQ : NQ + 3] = Rp
    Jw = np.zeros((1, 3, NX))
    Jw[0, :, NQ + 3 :] = Jr @ Rp
    position = Term("t", (Tp[:3, 3] - T_ref[:3, 3])[None], Jt, np.array([wt]), None)
    return position, Term("R", r[None], Jw, np.array([wr]), None)


def terms(
    problem: RetargetProblem,
    params: RetargetParams,
    frame: FrameInputs,
    pair_w: np.ndarray,
    q: np.ndarray,
    T_world_wrist: np.ndarray,
    q_prev: np.ndarray | None = None,
    T_prev: np.ndarray | None = None,
) -> dict[str, list[Term]]:
    """Every active term of the objective at (q, wrist), by the kernel's term names (a name may hold several:
    the smoothness has a joint, a position and a rotation part)."""
    kin = problem.kin
    hard = params.coupling_mode == "hard"
    c = frame.T_world_wrist[:3, 3]
    s = params.hand_scale
    active = np.flatnonzero(pair_w > MIN_PAIR_WEIGHT) if params.tactile_weight > 0 else np.zeros(0, dtype=int)
    rows = PointSet.concat(kin.tips, problem.pair_points.take(active), kin.tip_dirs)
    is_point = np.r_[np.ones(N_TIPS + len(active)), np.zeros(N_TIPS)]
    P, J = keypoints(kin, q, T_world_wrist, rows, is_point, hard)
    tip_t, pair_t = c + s * (frame.tip_pos - c), c + s * (frame.pair_pos[active] - c)
    n_tac = N_TIPS + len(active)
    out: dict[str, list[Term]] = {name: [] for name in TERM_NAMES}
    full = lambda n, v: np.full(n, float(v))  # noqa: E731
    out["tip_position"].append(
        Term("tip", P[:N_TIPS] - tip_t, J[:N_TIPS], full(N_TIPS, params.lambda_pos / N_TIPS), full(N_TIPS, EPS_POS))
    )
    out["tip_direction"].append(
        Term(
            "dir", P[n_tac:] - frame.tip_dir, J[n_tac:], full(N_TIPS, params.lambda_dir / N_TIPS), full(N_TIPS, EPS_DIR)
        )
    )
    if len(active):
        coef = params.tactile_weight / max(problem.tactile_norm, 1.0) * pair_w[active]
        out["tactile"].append(Term("tac", P[N_TIPS:n_tac] - pair_t, J[N_TIPS:n_tac], coef, full(len(active), EPS_POS)))
    Tp = T_world_wrist @ T_WRIST_PALM
    T_prior = frame.T_world_wrist @ params.T_wrist_offset(problem.side)
    out["wrist_prior"].extend(_pose_terms(Tp, T_prior, params.wrist_prior_pos, params.wrist_prior_rot))
    if q_prev is not None and T_prev is not None and params.smoothness > 0:
        Jq = np.zeros((1, NQ, NX))
        Jq[0, :, :NQ] = np.eye(NQ)
        out["smoothness"].append(Term("q", (q - q_prev)[None], Jq, np.array([params.smoothness]), None))
        out["smoothness"].extend(_pose_terms(Tp, T_prev, params.smoothness, params.smoothness))
    if params.penetration_weight > 0 and frame.hulls is not None and frame.T_object_world is not None:
        out["penetration"].extend(_penetration_terms(kin, params, frame, q, T_world_wrist, hard))
    if params.coupling_mode == "soft" and params.coupling > 0:
        c3, d = coupling_value_and_slope(q[J2_IDX])
        Jc = np.zeros((4, 1, NX))
        Jc[np.arange(4), 0, J3_IDX] = 1.0
        Jc[np.arange(4), 0, J2_IDX] = -d
        out["coupling"].append(Term("c", (q[J3_IDX] - c3)[:, None], Jc, full(4, params.coupling), None))
    return out


def _penetration_terms(
    kin: HandKinematics,
    params: RetargetParams,
    frame: FrameInputs,
    q: np.ndarray,
    T_world_wrist: np.ndarray,
    hard: bool,
) -> list[Term]:
    """max(0, margin - sd_o(P_k))^2 per collision sample k and object o near the measured wrist: sd the minimum
    over the object's pieces (within their bounding spheres grown by the margin) of the maximum over their planes;
    its Jacobian -n^T dP/dx with n the world normal of the plane that sets it."""
    hulls, T_ow = frame.hulls, frame.T_object_world
    assert hulls is not None and T_ow is not None
    margin = params.penetration_margin
    near = objects_within(hulls, T_ow, frame.T_world_wrist[:3, 3], HAND_REACH + margin)
    pts = kin.collision_points
    P, J = keypoints(kin, q, T_world_wrist, pts, np.ones(len(pts)), hard)
    r, rows = [], []
    for k in np.flatnonzero(near):
        po = P @ T_ow[k, :3, :3].T + T_ow[k, :3, 3]
        sphere = hulls.object_spheres[k]
        in_object = np.linalg.norm(po - sphere[:3], axis=1) <= sphere[3] + margin
        best, normal = np.full(len(po), np.inf), np.zeros((len(po), 3))
        for piece in range(hulls.object_pieces[k], hulls.object_pieces[k + 1]):
            ps = hulls.piece_spheres[piece]
            near_piece = in_object & (np.linalg.norm(po - ps[:3], axis=1) <= ps[3] + margin)
            planes = hulls.planes[hulls.piece_planes[piece] : hulls.piece_planes[piece + 1]]
            d = po @ planes[:, :3].T + planes[:, 3]
            d_max = np.where(near_piece, d.max(axis=1), np.inf)
            closer = d_max < best
            best[closer], normal[closer] = d_max[closer], planes[np.argmax(d, axis=1)[closer], :3]
        for i in np.flatnonzero(margin - best > 0):
            r.append(margin - best[i])
            rows.append(-(T_ow[k, :3, :3].T @ normal[i]) @ J[i])
    if not r:
        return []
    coef = np.full(len(r), params.penetration_weight)
    return [Term("pen", np.array(r)[:, None], np.array(rows)[:, None, :], coef, None)]


def objective(
    problem: RetargetProblem,
    params: RetargetParams,
    frame: FrameInputs,
    pair_w: np.ndarray,
    q: np.ndarray,
    T_world_wrist: np.ndarray,
    q_prev: np.ndarray | None = None,
    T_prev: np.ndarray | None = None,
) -> tuple[float, np.ndarray, np.ndarray, dict[str, float]]:
    """(smoothed value f, normal equations H (22, 22), gradient g (22,), exact term values by name)."""
    H, g = np.zeros((NX, NX)), np.zeros(NX)
    H[np.arange(NQ), np.arange(NQ)] += 1e-12  # keeps a joint no term moves solvable
    f = 0.0
    values = {}
    for name, ts in terms(problem, params, frame, pair_w, q, T_world_wrist, q_prev, T_prev).items():
        f += sum(t.accumulate(H, g) for t in ts)
        values[name] = sum(t.value for t in ts)
    return f, H, g, values
