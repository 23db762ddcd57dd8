"""The per-iteration kinematic state of the retargeting solver: DexH13 FK and Jacobians, computed once per
iteration for every point the objective needs (mink's ``Configuration``, specialised to a floating hand).

Unknowns ``x = [q (16), v (3), w (3)]`` (22): the DexH13 joints (``DEXH13_JOINT_NAMES`` order) and a twist of
the robot wrist. The wrist is updated by the retraction

    t_world_wrist <- t_world_wrist + v,    R_world_wrist <- Exp(w) @ R_world_wrist

i.e. ``(v, w)`` is the wrist frame's velocity in pinocchio's LOCAL_WORLD_ALIGNED convention: the linear
velocity of the wrist origin and the angular velocity, both in world axes (linear first, as pinocchio orders
it). The palm is rigidly at ``T_world_wrist @ T_WRIST_PALM``.

Jacobians come from pinocchio: one ``computeJointJacobians`` per iteration gives every joint's placement and
the world-frame (here: palm-frame, the model is fixed-base) spatial Jacobian ``data.J`` (column k = joint k's
twist, velocity taken at the palm origin). For a point p rigidly attached to body b, in world axes:

    dp/dq_k = R_wp (Jv_k + Jw_k x p_palm) = Jv_k' + Jw_k' x (p - t_wp)     (k an ancestor of b, else 0)
    dp/dv = I,   dp/dw = -[p - t_world_wrist]x

which is pinocchio's LOCAL_WORLD_ALIGNED point Jacobian ``J_v - [p - p_link]x J_w`` written once for all
points: a single (n, 3) @ (3, 66) product gives every cross product. A direction d fixed in body b:
``dd/dq_k = Jw_k' x d``, ``dd/dw = -[d]x``, ``dd/dv = 0``.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robopaint_studio.models.dexh13 import (
    _COUPLING,
    COUPLING_Q2,
    DEXH13_FINGERS,
    T_WRIST_PALM,
    DexH13Model,
)

__all__ = [
    "NX",
    "NQ",
    "HandKinematics",
    "PointLayout",
    "PointSet",
    "FrameState",
    "exp_so3",
    "pose_residual",
    "retract_wrist",
    "coupling_scalar",
    "coupling_value_and_slope",
    "J2_IDX",
    "J3_IDX",
]

NQ = 16
NX = NQ + 6
#: joint_2 / joint_3 of every finger in ``DEXH13_JOINT_NAMES`` order
J2_IDX = np.array([4 * k + 2 for k in range(4)])
J3_IDX = J2_IDX + 1

#: EPS9[3 c + i, j] = Levi-Civita eps_{i j c}: (EPS9 @ W).reshape(3, 3 * m)[c, i * m + k] = (W_k x e_c)_i, so that
#: r @ that = (W_k x r)_i for every row r at once.
_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0
EPS9 = np.ascontiguousarray(np.transpose(_EPS, (2, 0, 1)).reshape(9, 3))

_R_WRIST_PALM = np.ascontiguousarray(T_WRIST_PALM[:3, :3])
_PALM_AT_WRIST = bool(np.allclose(T_WRIST_PALM[:3, 3], 0.0))
_A_TEMPLATE = np.zeros((6, NX))
_A_TEMPLATE[[0, 1, 2, 3, 4, 5], [NQ, NQ + 1, NQ + 2, NQ + 3, NQ + 4, NQ + 5]] = 1.0

_PCHIP_X = np.asarray(_COUPLING.x, dtype=np.float64)
_PCHIP_C = np.asarray(_COUPLING.c, dtype=np.float64)  # (4, nseg): c0 dx^3 + c1 dx^2 + c2 dx + c3


_PX = [float(x) for x in _PCHIP_X]
_PC = [[float(v) for v in col] for col in _PCHIP_C.T]  # per segment (c0, c1, c2, c3)


def coupling_scalar(q2: float) -> tuple[float, float]:
    """:func:`coupling_value_and_slope` for one float (pure Python: no array overhead)."""
    lo, hi = _PX[0], _PX[-1]
    inside = lo <= q2 <= hi
    x = lo if q2 < lo else hi if q2 > hi else q2
    i = bisect.bisect_right(_PX, x) - 1
    i = 0 if i < 0 else len(_PC) - 1 if i >= len(_PC) else i
    c0, c1, c2, c3 = _PC[i]
    dx = x - _PX[i]
    val = ((c0 * dx + c1) * dx + c2) * dx + c3
    slope = (3.0 * c0 * dx + 2.0 * c1) * dx + c2 if inside else 0.0
    return val, slope


def coupling_value_and_slope(q2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(coupled_joint3(q2), coupled_joint3_derivative(q2))`` without SciPy's per-call overhead (the same
    PCHIP pieces; q2 clipped to [0, 1.57], slope 0 outside)."""
    q2 = np.asarray(q2, dtype=np.float64)
    qc = np.clip(q2, COUPLING_Q2[0], COUPLING_Q2[-1])
    i = np.clip(np.searchsorted(_PCHIP_X, qc, side="right") - 1, 0, _PCHIP_C.shape[1] - 1)
    dx = qc - _PCHIP_X[i]
    c0, c1, c2, c3 = _PCHIP_C[0, i], _PCHIP_C[1, i], _PCHIP_C[2, i], _PCHIP_C[3, i]
    val = ((c0 * dx + c1) * dx + c2) * dx + c3
    slope = (3.0 * c0 * dx + 2.0 * c1) * dx + c2
    inside = (q2 >= COUPLING_Q2[0]) & (q2 <= COUPLING_Q2[-1])
    return val, np.where(inside, slope, 0.0)


# ---------------------------------------------------------------------------------------------------------------
# SO(3) helpers (3x3 on Python floats: faster than SciPy for one rotation)


def exp_so3_rows(wx: float, wy: float, wz: float) -> tuple[tuple[float, float, float], ...]:
    """Rodrigues on Python floats: the three rows of Exp(w) for the rotation vector (wx, wy, wz).

    The one implementation behind :func:`exp_so3`, :func:`retract_wrist` and the solver's palm retraction,
    which run once per solver iteration, where numpy's per-call overhead would dominate."""
    th2 = wx * wx + wy * wy + wz * wz
    if th2 < 1e-16:
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    return (
        (1.0 - b * (wy * wy + wz * wz), b * wx * wy - a * wz, b * wx * wz + a * wy),
        (b * wx * wy + a * wz, 1.0 - b * (wx * wx + wz * wz), b * wy * wz - a * wx),
        (b * wx * wz - a * wy, b * wy * wz + a * wx, 1.0 - b * (wx * wx + wy * wy)),
    )


def exp_so3(w: np.ndarray) -> np.ndarray:
    """Rodrigues: the rotation matrix of rotation vector w (3,)."""
    return np.array(exp_so3_rows(float(w[0]), float(w[1]), float(w[2])))


def pose_residual(T: np.ndarray, T_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(dt (3,), r (3,), Jr (3, 3))`` of T against T_ref: ``dt = t - t_ref``; ``r = vee(skew(M))`` with
    ``M = R R_ref^T`` (= sin(angle) * axis: the rotation vector to first order, no trigonometry) and
    ``Jr = (tr(M) I - M) / 2`` = d r / d w under the wrist retraction (R <- Exp(w) R)."""
    dt = T[:3, 3] - T_ref[:3, 3]
    M = T[:3, :3] @ T_ref[:3, :3].T
    r = 0.5 * np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
    Jr = -0.5 * M
    Jr.flat[::4] += 0.5 * (M[0, 0] + M[1, 1] + M[2, 2])
    return dt, r, Jr


def retract_wrist(T: np.ndarray, dv: np.ndarray, dw: np.ndarray) -> np.ndarray:
    """``T_world_wrist`` moved by the LOCAL_WORLD_ALIGNED twist (dv, dw): t + dv, Exp(dw) R.

    Scalar code (Rodrigues and the 3 x 3 product on Python floats, one array built at the end): this runs once
    per solver iteration, where numpy's per-call overhead would dominate."""
    wx, wy, wz = dw.tolist() if isinstance(dw, np.ndarray) else [float(x) for x in dw]
    e = exp_so3_rows(wx, wy, wz)
    (r0, r1, r2, t0), (r3, r4, r5, t1), (r6, r7, r8, t2) = T[:3].tolist()
    v0, v1, v2 = dv.tolist() if isinstance(dv, np.ndarray) else [float(x) for x in dv]
    out = []
    for (e0, e1, e2), tv in zip(e, (t0 + v0, t1 + v1, t2 + v2), strict=True):
        out.append((e0 * r0 + e1 * r3 + e2 * r6, e0 * r1 + e1 * r4 + e2 * r7, e0 * r2 + e1 * r5 + e2 * r8, tv))
    out.append((0.0, 0.0, 0.0, 1.0))
    return np.array(out)


# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PointSet:
    """Points (or directions) rigidly attached to the hand's bodies: ``body`` (n,) indexes
    :attr:`HandKinematics.bodies`, ``local`` (n, 3) are coordinates in that body's joint frame, ``mask`` (n, 22)
    is 1 where x moves the point (ancestor joints and the 6 wrist columns)."""

    body: np.ndarray
    local: np.ndarray
    mask: np.ndarray

    def __len__(self) -> int:
        return len(self.body)

    def take(self, idx: np.ndarray) -> PointSet:
        return PointSet(self.body[idx], self.local[idx], self.mask[idx])

    @staticmethod
    def concat(*sets: PointSet) -> PointSet:
        return PointSet(
            np.concatenate([s.body for s in sets]),
            np.concatenate([s.local for s in sets]),
            np.concatenate([s.mask for s in sets]),
        )


class HandKinematics:
    """Pinocchio FK + Jacobians of one DexH13 hand for the solver, with the point sets the objective uses:
    the 4 fingertip sites (index, middle, ring, thumb), their pointing directions (the distal pad's +y axis:
    along the finger, base -> tip, as on the glove's distal pads) and every taxel (``pad_names`` order,
    concatenated: the ``dex_flat`` index space of a correspondence)."""

    #: the distal pad of each finger (direction keypoint), same order as the tips
    DISTAL_PADS = ("index_tactile_link_2", "middle_tactile_link_2", "ring_tactile_link_2", "thumb_tactile_link_1")

    def __init__(self, dex: DexH13Model) -> None:
        self.dex = dex
        self.side = dex.side
        model: pin.Model = dex._model  # noqa: SLF001 (same package family: the loaded pinocchio model)
        self.model = model
        self.data = model.createData()
        joint_ids = [model.getJointId(n) for n in dex.joint_names]
        self._q_idx = np.array([model.joints[j].idx_q for j in joint_ids])
        self._v_idx = np.array([model.joints[j].idx_v for j in joint_ids])
        self._identity_order = bool(
            np.array_equal(self._q_idx, np.arange(NQ)) and np.array_equal(self._v_idx, np.arange(NQ)) and model.nq == NQ
        )
        self._qp = np.zeros(model.nq)
        self.lower = dex.lower.copy()
        self.upper = dex.upper.copy()

        def frame(name: str) -> pin.Frame:
            return model.frames[model.getFrameId(name)]

        tips = [frame(n) for n in dex.tip_names]
        dpads = [frame(f"{self.side}_{p}") for p in self.DISTAL_PADS]
        pads = [frame(p) for p in dex.pad_names]
        used = sorted({f.parentJoint for f in tips + dpads + pads})
        #: pinocchio joint ids whose placement the solver reads each iteration
        self.bodies = np.array(used)
        self._body_list = [int(j) for j in used]
        body_of = {j: i for i, j in enumerate(used)}
        # ancestor mask (our column order) per body, wrist columns always on
        col_of_joint = {j: c for c, j in enumerate(joint_ids)}
        masks = np.zeros((len(used), NX))
        for i, j in enumerate(used):
            jj = j
            while jj > 0:
                if jj in col_of_joint:
                    masks[i, col_of_joint[jj]] = 1.0
                jj = model.parents[jj]
            masks[i, NQ:] = 1.0
        self._body_mask = masks

        def point_set(bodies: list[int], local: np.ndarray) -> PointSet:
            b = np.array([body_of[j] for j in bodies], dtype=np.intp)
            return PointSet(b, np.asarray(local, dtype=np.float64).reshape(-1, 3), masks[b])

        self.tips = point_set([f.parentJoint for f in tips], np.array([f.placement.translation for f in tips]))
        self.tip_dirs = point_set([f.parentJoint for f in dpads], np.array([f.placement.rotation[:, 1] for f in dpads]))
        tax_b: list[int] = []
        tax_p: list[np.ndarray] = []
        for name, f in zip(dex.pad_names, pads, strict=True):
            T = dex.taxel_poses(name)
            tax_p.append(T[:, :3, 3] @ f.placement.rotation.T + f.placement.translation)
            tax_b.extend([f.parentJoint] * len(T))
        self.taxels = point_set(tax_b, np.concatenate(tax_p))
        self.n_taxels = len(self.taxels)
        self.finger_names = DEXH13_FINGERS
        self._full_layout: PointLayout | None = None

    # ------------------------------------------------------------------------------------------------
    def layout(self, points: PointSet, dirs: PointSet | None = None) -> PointLayout:
        """The evaluation layout of a point set and a direction set (default: the tip directions), stacked
        into one row set: only the bodies they sit on are read from pinocchio each iteration."""
        dirs = self.tip_dirs if dirs is None else dirs
        rows = PointSet.concat(points, dirs)
        used, inv = np.unique(rows.body, return_inverse=True)
        is_point = np.concatenate([np.ones(len(points)), np.zeros(len(dirs))])
        onehot_t = np.zeros((len(used), len(inv)))
        onehot_t[inv, np.arange(len(inv))] = 1.0
        return PointLayout(
            [int(j) for j in self.bodies[used]],
            PointSet(inv, rows.local, rows.mask),
            len(points),
            len(dirs),
            is_point,
            self._body_mask[used],
            onehot_t,
            np.concatenate([rows.local, is_point[:, None]], axis=1),
            self._body_mask[used][:, None, None, :],
        )

    def update(self, q: np.ndarray, joint_ids: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """FK + Jacobians at q (16,): ``(H (nb, 4, 4), J6 (6, 16))`` with H the palm-frame placements of the
        pinocchio joints ``joint_ids`` and J6 the palm-frame spatial Jacobian (velocity at the palm origin;
        our column order)."""
        if self._identity_order:
            qp = q
        else:
            qp = self._qp
            qp[self._q_idx] = q
        pin.computeJointJacobians(self.model, self.data, qp)
        oMi = self.data.oMi
        H = np.array([oMi[j].homogeneous for j in joint_ids])
        J6 = self.data.J if self._identity_order else self.data.J[:, self._v_idx]
        return H, J6

    def forward(self, q: np.ndarray, T_world_wrist: np.ndarray) -> dict[str, np.ndarray]:
        """World keypoints at (q, wrist): ``tip_pos`` (4, 3), ``tip_dir`` (4, 3), ``taxels`` (n_taxels, 3)."""
        if self._full_layout is None:
            self._full_layout = self.layout(PointSet.concat(self.tips, self.taxels))
        st = FrameState(
            self,
            np.asarray(q, dtype=np.float64),
            np.asarray(T_world_wrist, dtype=np.float64),
            self._full_layout,
            jacobians=False,
        )
        return {"tip_pos": st.pos[:4].copy(), "tip_dir": st.dirs.copy(), "taxels": st.pos[4:].copy()}

    def batch_forward(self, Q: np.ndarray, T_world_wrist: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`forward` over frames: Q (n, 16), T (n, 4, 4) -> (n, ...) arrays."""
        outs = [self.forward(q, T) for q, T in zip(Q, T_world_wrist, strict=True)]
        return {k: np.stack([o[k] for o in outs]) for k in ("tip_pos", "tip_dir", "taxels")}


@dataclass(frozen=True)
class PointLayout:
    """What one evaluation reads: pinocchio joint ids ``joint_ids`` and the stacked rows (``n_points``
    points, then ``n_dirs`` directions) whose ``body`` indexes that list (see :meth:`HandKinematics.layout`);
    ``is_point`` is 1 on point rows, 0 on direction rows."""

    joint_ids: list[int]
    rows: PointSet
    n_points: int
    n_dirs: int
    is_point: np.ndarray
    #: (B, 22) the ancestor mask of each body of ``joint_ids``
    body_mask: np.ndarray
    #: (B, n + m) one-hot of each row's body (for per-body moments)
    onehot_t: np.ndarray
    #: (n + m, 4) homogeneous local coordinates (points: w = 1, directions: w = 0)
    local_h: np.ndarray
    #: (B, 1, 1, 22) body_mask broadcastable against the per-body Jacobian factors
    body_mask4: np.ndarray


class FrameState:
    """Everything the terms need at one (q, T_world_wrist): the layout's rows ``P`` (n + m, 3) (world positions
    of n points, then m world directions; views ``pos`` and ``dirs``) and their Jacobians in factored form.

    Every row i sits on one body b(i), and its Jacobian is linear in ``rho_i = [P_i, is_point]`` (directions:
    ``[d_i, 0]``): ``J_i = sum_a rho_ia G[b(i), a]`` with ``G`` (B, 4, 3, 22) per body: the three
    cross-product matrices of the augmented spatial Jacobian's angular part and its linear part taken at the
    world origin, masked to the body's ancestor joints. The solver builds the normal equations from per-body
    moments of rho, so its cost hardly grows with the number of tactile pairs; ``J`` (n + m, 3, 22) is
    materialised on demand (terms' ``compute``, tests).

    ``q_eff`` is the joint vector FK ran at (joint_3 replaced by the linkage when ``hard_coupling``; the
    Jacobian's joint_2 columns then carry the chain rule and the joint_3 columns are zero)."""

    __slots__ = (
        "q",
        "q_eff",
        "T_world_wrist",
        "P",
        "rho",
        "G",
        "body",
        "pos",
        "dirs",
        "n_points",
        "n_dirs",
        "hard_coupling",
        "_J",
    )

    def __init__(
        self,
        kin: HandKinematics,
        q: np.ndarray,
        T_world_wrist: np.ndarray,
        layout: PointLayout,
        *,
        jacobians: bool = True,
        hard_coupling: bool = False,
    ) -> None:
        self.q = q
        self.T_world_wrist = T_world_wrist
        self.hard_coupling = hard_coupling
        if hard_coupling:
            q_eff = q.copy()
            c3, slope = coupling_value_and_slope(q[J2_IDX])
            q_eff[J3_IDX] = c3
        else:
            q_eff = q
        self.q_eff = q_eff
        Hb, J6 = kin.update(q_eff, layout.joint_ids)
        rows = layout.rows
        self.n_points, self.n_dirs = layout.n_points, layout.n_dirs
        self.body = rows.body
        self._J = None
        T_wp = T_world_wrist @ T_WRIST_PALM
        # rho_i = T_world_body @ [local_i, 1 or 0] = [P_i, is_point]: positions (directions) in one product
        rho = np.einsum("nij,nj->ni", (T_wp @ Hb)[rows.body], layout.local_h)
        self.rho = rho
        P = rho[:, :3]
        self.P = P
        self.pos = P[: self.n_points]
        self.dirs = P[self.n_points :]
        if not jacobians:
            self.G = None
            return
        # augmented spatial Jacobian A (6, 22), world axes, velocities at the palm origin t_wp
        R_wp = T_wp[:3, :3]
        t_wp = T_wp[:3, 3]
        A = _A_TEMPLATE.copy()
        A[:, :NQ] = (R_wp @ J6.reshape(2, 3, NQ)).reshape(6, NQ)
        if not _PALM_AT_WRIST:
            o = t_wp - T_world_wrist[:3, 3]  # v of the wrist-rotation columns at the palm origin: e_c x o
            A[0, NQ + 4], A[0, NQ + 5] = o[2], -o[1]
            A[1, NQ + 3], A[1, NQ + 5] = -o[2], o[0]
            A[2, NQ + 3], A[2, NQ + 4] = o[1], -o[0]
        base = np.empty((4, 3, NX))
        E = base[:3]
        E[:] = (EPS9 @ A[3:]).reshape(3, 3, NX)  # E[c][i, k] = (A_w[:, k] x e_c)_i
        # linear part moved to the world origin: v0_k = v_k - w_k x t_wp
        base[3] = A[:3] - (t_wp @ E.reshape(3, 3 * NX)).reshape(3, NX)
        G = base * layout.body_mask4
        if hard_coupling:  # chain rule through joint_3 = c(joint_2), after masking (joint_3 moves fewer bodies)
            G[..., J2_IDX] += G[..., J3_IDX] * slope
            G[..., J3_IDX] = 0.0
        self.G = G

    @property
    def J(self) -> np.ndarray:
        """(n + m, 3, 22) row Jacobians ``d P / d x`` (materialised from the factored form)."""
        if self._J is None:
            self._J = np.einsum("na,najk->njk", self.rho, self.G[self.body])
        return self._J

    @property
    def Jpos(self) -> np.ndarray:
        return self.J[: self.n_points]

    @property
    def Jdir(self) -> np.ndarray:
        return self.J[self.n_points :]
