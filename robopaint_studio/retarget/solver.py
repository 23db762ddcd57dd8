"""Per-frame retargeting solver and the episode driver the GUI uses (live single frames, background episodes
with progress, cancellation and a small result cache).

Pipeline::

    problem  = RetargetProblem.load(side)                       # DexH13 FK/Jacobians + correspondence
    inputs   = EpisodeInputs.from_episode(episode, problem)     # glove keypoints/taxels/forces, all frames,
                                                                #   parameter-independent (computed once)
    sol      = solve_episode(inputs, params, progress=..., cancel=...)   # cheap to redo for new params
    frame    = solve_frame(inputs.frame(i), params, warm_start=sol.frame(i - 1))

Method (per frame): Levenberg-Marquardt on the objective of :mod:`robopaint_studio.retarget.terms` over
``x = [q (16), wrist twist (6)]`` (:mod:`robopaint_studio.retarget.frame_state`), with the paper's norm terms
handled by IRLS (each iteration re-weights them by 1 / sqrt(|r|^2 + eps^2)). One FK + Jacobian evaluation per
iteration serves both the acceptance test of the last step and the next step's normal equations (22 x 22,
Marquardt damping ``damping * diag(H)``; a step that raises the objective is rejected and the damping grown).
Joint limits are hard: a projected Newton active set (a joint at a bound whose gradient pushes outward is held
there and removed from the system), then the step is clipped to the box. This costs one extra 22 x 22 solve
at most, where a QP per iteration would cost a dense QP solve; bounds are active only in a minority of frames.
Warm start: the previous frame's joints, and its wrist correction relative to the measured wrist carried over
to this frame's measurement (a cold start: the wrist prior's target). The wrist prior's target is the measured
wrist composed with the params' glove-wrist -> robot-wrist offset (:func:`prior_target`, ``_Plan.T_off``).
Stops when the update's norm falls below ``tolerance`` or the objective's relative decrease does, or when the
next decrease extrapolated from the last two (IRLS converges linearly) does, or after ``iterations``.

Evaluation (``_Fused``): one pinocchio ``computeJointJacobians`` per trial point, every fingertip, direction
and tactile row in one product, residuals in the palm frame (the wrist columns of every row Jacobian are then
constant), the normal equations from per-body moments of the weighted rows, and the regularisers added to
(H, g) analytically in scalar code. Trial points only get the objective; the normal equations are built at
accepted points the solve continues from. Internally the wrist twist is in palm axes; the objective, and so
the solution, are those of :mod:`~robopaint_studio.retarget.terms` (a test compares both evaluations).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg import get_lapack_funcs

from robopaint_studio.models.dexh13 import T_WRIST_PALM, DexH13Model
from robopaint_studio.models.glove import GLOVE_JOINT_NAMES, GloveModel
from robopaint_studio.retarget.frame_state import (
    _PALM_AT_WRIST,
    _R_WRIST_PALM,
    EPS9,
    J2_IDX,
    J3_IDX,
    NQ,
    NX,
    FrameState,
    HandKinematics,
    PointLayout,
    coupling_scalar,
    coupling_value_and_slope,
    exp_so3_rows,
)
from robopaint_studio.retarget.keypoints import GloveFrames, GloveKeypointModel
from robopaint_studio.retarget.terms import (
    EPS_DIR,
    EPS_POS,
    MIN_PAIR_WEIGHT,
    N_TIPS,
    FrameTargets,
    RobustRows,
)

__all__ = [
    "EpisodeInputs",
    "EpisodeSolution",
    "FrameInputs",
    "FrameSolution",
    "RetargetProblem",
    "SolutionCache",
    "DEFAULT_CACHE",
    "pair_weights",
    "prior_target",
    "solve_episode",
    "solve_frame",
]


# ---------------------------------------------------------------------------------------------------------------
# Problem (models) and inputs (per-episode precompute)


class RetargetProblem:
    """One hand's retargeting setup: the DexH13 kinematics and the glove -> DexH13 taxel correspondence
    (anything with ``glove_flat``, ``dex_flat``, ``weight`` arrays, e.g.
    :class:`~robopaint_studio.retarget.correspondence.Correspondence`)."""

    def __init__(self, dex: DexH13Model, correspondence: Any, *, glove: GloveModel | None = None) -> None:
        self.dex = dex
        self.side = dex.side
        self.kin = HandKinematics(dex)
        self.glove = glove
        self.correspondence = correspondence
        self.glove_flat = np.asarray(correspondence.glove_flat, dtype=np.intp)
        self.dex_flat = np.asarray(correspondence.dex_flat, dtype=np.intp)
        self.pair_weight = np.asarray(correspondence.weight, dtype=np.float64)
        if len(self.dex_flat) and (self.dex_flat.max() >= self.kin.n_taxels or self.dex_flat.min() < 0):
            raise ValueError("correspondence dex_flat out of range of the DexH13 model's taxels")
        #: M of the paper's 1/M: distinct glove taxels in the correspondence
        self.tactile_norm = float(len(np.unique(self.glove_flat))) if len(self.glove_flat) else 1.0
        self.pair_points = self.kin.taxels.take(self.dex_flat)
        self._keypoints: GloveKeypointModel | None = None

    @classmethod
    def load(
        cls,
        side: str,
        *,
        hand_urdf: str | None = None,
        glove_urdf: str | None = None,
        correspondence: Any = None,
    ) -> RetargetProblem:
        """Our (or the given) DexH13 and glove models of ``side`` and the default correspondence."""
        dex = DexH13Model.load(side=side, urdf_path=hand_urdf)  # type: ignore[arg-type]
        glove = GloveModel.load(side=side, urdf_path=glove_urdf)  # type: ignore[arg-type]
        if correspondence is None:
            from robopaint_studio.retarget.correspondence import build_default_correspondence

            correspondence = build_default_correspondence(glove, dex)
        return cls(dex, correspondence, glove=glove)

    @property
    def keypoints(self) -> GloveKeypointModel:
        if self._keypoints is None:
            if self.glove is None:
                raise ValueError("this problem has no glove model")
            self._keypoints = GloveKeypointModel(self.glove)
        return self._keypoints


@dataclass
class FrameInputs:
    """One frame's targets (world frame, metres): glove ``tip_pos`` / ``tip_dir`` (4, 3) in DexH13 tip order,
    ``pair_pos`` (P, 3) the glove taxel of every correspondence pair, ``pair_force`` (P,) its normal force (N,
    absolute), the measured wrist ``T_world_wrist`` (4, 4)."""

    problem: RetargetProblem
    tip_pos: np.ndarray
    tip_dir: np.ndarray
    pair_pos: np.ndarray
    pair_force: np.ndarray
    T_world_wrist: np.ndarray
    index: int = 0
    #: precomputed pair weights (force weight x correspondence weight) for this frame, or None
    pair_w: np.ndarray | None = None


@dataclass
class EpisodeInputs:
    """The parameter-independent precompute of one hand over an episode: (n, ...) arrays as in
    :class:`FrameInputs`. ``key`` names the episode and hand for the result cache."""

    problem: RetargetProblem
    key: str
    tip_pos: np.ndarray
    tip_dir: np.ndarray
    pair_pos: np.ndarray
    pair_force: np.ndarray
    T_world_wrist: np.ndarray

    def __len__(self) -> int:
        return len(self.tip_pos)

    @property
    def n_frames(self) -> int:
        return len(self.tip_pos)

    def frame(self, i: int, pair_w: np.ndarray | None = None) -> FrameInputs:
        return FrameInputs(
            self.problem,
            self.tip_pos[i],
            self.tip_dir[i],
            self.pair_pos[i],
            self.pair_force[i],
            self.T_world_wrist[i],
            int(i),
            pair_w,
        )

    @classmethod
    def from_glove_frames(
        cls, problem: RetargetProblem, frames: GloveFrames, pair_force: np.ndarray | None, *, key: str
    ) -> EpisodeInputs:
        n = len(frames)
        P = len(problem.glove_flat)
        pf = np.zeros((n, P)) if pair_force is None else np.abs(np.asarray(pair_force, dtype=np.float64))
        return cls(
            problem,
            key,
            frames.tip_pos,
            frames.tip_dir,
            np.ascontiguousarray(frames.taxels[:, problem.glove_flat]),
            pf,
            frames.T_world_wrist,
        )

    @classmethod
    def from_arrays(
        cls,
        problem: RetargetProblem,
        glove_joints: np.ndarray,
        T_world_wrist: np.ndarray,
        pair_force: np.ndarray | None = None,
        *,
        key: str = "arrays",
    ) -> EpisodeInputs:
        """From glove joints (n, 29) in ``GLOVE_JOINT_NAMES`` order, wrists (n, 4, 4) and the pairs' normal
        forces (n, P) in newtons (None: no contact)."""
        frames = problem.keypoints.frames(glove_joints, T_world_wrist)
        return cls.from_glove_frames(problem, frames, pair_force, key=key)

    @classmethod
    def from_episode(
        cls, episode: Any, problem: RetargetProblem, *, frames: slice | None = None, key: str | None = None
    ) -> EpisodeInputs:
        """Read one hand of a DF-2 :class:`~robopaint_studio.episode.Episode` (the problem's side): joints by
        name, wrist poses, per-taxel tactile (normal component) of the correspondence's pads. Non-finite wrist
        poses are carried forward from the last finite one."""
        hand = episode.hands[problem.side]
        sel = slice(None) if frames is None else frames
        Q = hand.joints_by_name(list(GLOVE_JOINT_NAMES), sel)
        T = hand.T_world_wrist(sel)
        T = _fill_poses(T)
        force = None
        if hand.tactile_layout is not None and problem.correspondence is not None:
            from robopaint_studio.retarget.tactile import gather_glove_forces

            corr = problem.correspondence
            pads = [p for p in dict.fromkeys(corr.glove_pad.tolist()) if p in hand.tactile_layout.names]
            per_pad = hand.tactile(sel, pads=pads)
            force = np.abs(gather_glove_forces(per_pad, problem.correspondence)[..., 2])
        k = key if key is not None else f"{getattr(episode, 'path', 'episode')}:{problem.side}:{sel}"
        return cls.from_arrays(problem, Q, T, force, key=k)


def _fill_poses(T: np.ndarray) -> np.ndarray:
    good = np.isfinite(T).all(axis=(1, 2))
    if good.all():
        return T
    if not good.any():
        raise ValueError("no finite wrist pose in the episode")
    T = T.copy()
    first = int(np.argmax(good))
    T[:first] = T[first]
    for i in range(first + 1, len(T)):
        if not good[i]:
            T[i] = T[i - 1]
    return T


def pair_weights(pair_force: np.ndarray, problem: RetargetProblem, params: Any) -> np.ndarray:
    """(..., P) tactile pair weights: correspondence weight x force_weight(clip(F / force_full_scale, 0, 1))."""
    from robopaint_studio.retarget.tactile import force_weight, normalised_force

    F = normalised_force(pair_force, full_scale=params.force_full_scale, totals=True)
    return problem.pair_weight * force_weight(F, k=params.force_k, f0=params.force_f0)


# ---------------------------------------------------------------------------------------------------------------
# Solutions


@dataclass
class FrameSolution:
    """One frame's result: joints ``q`` (16,), robot wrist ``T_world_wrist`` (4, 4), the term values at the
    solution (``losses``: exact paper norms for the kinematic/tactile terms, see
    :mod:`~robopaint_studio.retarget.terms`; ``"total"`` their sum), ``iterations``, ``converged``.
    ``T_measured`` is the measured wrist of the frame (used to warm-start the next one)."""

    q: np.ndarray
    T_world_wrist: np.ndarray
    losses: dict[str, float]
    iterations: int
    converged: bool
    T_measured: np.ndarray | None = None
    #: q minus the warm start's q (the joint velocity per frame), used to extrapolate the next warm start
    q_step: np.ndarray | None = None


@dataclass
class EpisodeSolution:
    """A solved episode (or its first ``n_solved`` frames when ``cancelled``): ``q`` (n, 16),
    ``T_world_wrist`` (n, 4, 4), ``losses`` {term: (n,)}, ``iterations`` (n,), ``converged`` (n,) bool."""

    key: str
    params_hash: str
    q: np.ndarray
    T_world_wrist: np.ndarray
    losses: dict[str, np.ndarray]
    iterations: np.ndarray
    converged: np.ndarray
    n_solved: int
    cancelled: bool = False
    T_measured: np.ndarray | None = field(default=None, repr=False)
    seconds: float = 0.0

    def frame(self, i: int) -> FrameSolution:
        return FrameSolution(
            self.q[i].copy(),
            self.T_world_wrist[i].copy(),
            {k: float(v[i]) for k, v in self.losses.items()},
            int(self.iterations[i]),
            bool(self.converged[i]),
            None if self.T_measured is None else self.T_measured[i],
            self.q[i] - self.q[i - 1] if i > 0 else None,
        )


class SolutionCache:
    """A tiny in-memory LRU of :class:`EpisodeSolution` by (episode key, params hash); thread-safe."""

    def __init__(self, maxsize: int = 8) -> None:
        self.maxsize = int(maxsize)
        self._d: OrderedDict[tuple[str, str], EpisodeSolution] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def get(self, key: str, params_hash: str) -> EpisodeSolution | None:
        with self._lock:
            sol = self._d.get((key, params_hash))
            if sol is None:
                self.misses += 1
                return None
            self._d.move_to_end((key, params_hash))
            self.hits += 1
            return sol

    def put(self, sol: EpisodeSolution) -> None:
        with self._lock:
            self._d[(sol.key, sol.params_hash)] = sol
            self._d.move_to_end((sol.key, sol.params_hash))
            while len(self._d) > self.maxsize:
                self._d.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._d.clear()

    def __len__(self) -> int:
        return len(self._d)


DEFAULT_CACHE = SolutionCache()


def _params_hash(params: Any) -> str:
    h = getattr(params, "hash", None)
    return str(h()) if callable(h) else repr(params)


# ---------------------------------------------------------------------------------------------------------------
# The per-frame solve


def _evaluate(
    kin: HandKinematics,
    q: np.ndarray,
    T: np.ndarray,
    layout: PointLayout,
    robust: RobustRows,
    terms: list,
    tg: FrameTargets,
    hard: bool,
) -> tuple[float, np.ndarray, np.ndarray, dict[str, float]]:
    """Smoothed objective, IRLS normal equations (H, g) and the exact term values at (q, T)."""
    st = FrameState(kin, q, T, layout, hard_coupling=hard)
    H = np.zeros((NX, NX))
    g = np.zeros(NX)
    values: dict[str, float] = {}
    f, r = robust.accumulate(st, H, g, layout)
    values["_robust_r"] = r  # type: ignore[assignment]  # exact values computed once, at the end
    for term in terms:
        out = term.accumulate(st, tg, H, g)
        if out is not None:
            f += out[0]
            values[term.name] = out[1]
    return f, H, g, values


def _losses(values: dict[str, float], robust: RobustRows) -> dict[str, float]:
    values = dict(values)
    values.update(robust.values(values.pop("_robust_r")))  # type: ignore[arg-type]
    out = {n: values.get(n, 0.0) for n in _TERM_NAMES}
    out["total"] = float(sum(out.values()))
    return out


#: relative decrease of the objective below which a warm-started frame counts as converged (besides
#: ``tolerance``; a cold start uses 1 % of it)
REL_TOL = 1e-2
#: absolute decrease of the objective below which a frame counts as converged (0.04 mm of one fingertip at
#: lambda_pos = 1)
ABS_TOL = 1e-8
#: warm start at q_{t-1} + (q_{t-1} - q_{t-2}) (constant joint velocity) rather than q_{t-1}
EXTRAPOLATE = True
_TRUE6 = np.ones(6, dtype=bool)
_ONES3 = np.ones(3)
_posv = get_lapack_funcs("posv", (np.zeros((2, 2)),))


def _spd_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve the damped normal equations (SPD) by Cholesky (LAPACK posv); least squares if not SPD."""
    _, x, info = _posv(A, b, lower=False, overwrite_a=True, overwrite_b=False)
    if info != 0:
        return np.linalg.lstsq(A, b, rcond=None)[0]
    return x


_TERM_NAMES = ["tip_position", "tip_direction", "tactile", "wrist_prior", "smoothness", "coupling"]


class _Rows:
    """The evaluation arrays of one row set (4 tips, 4 directions, then the active pairs), restricted to the
    bodies those rows sit on and sorted by body: ``perm`` (n,) the canonical row of each sorted row,
    ``group`` (n,) its term (0 tips, 1 directions, 2 tactile), ``refs`` / ``mask4`` of the used bodies,
    ``local_h`` (n, 4) homogeneous local coordinates, ``flat`` gather indices of each row's rho in
    ``(local_h @ Hb.reshape(4 B, 4).T)`` (``flat_r`` raveled), ``starts`` the first row of each body, ``eps`` /
    ``eps2``, ``src`` the canonical row of each sorted row, ``ybuf`` / ``ybuf_t`` the moments' scatter buffer."""

    __slots__ = (
        "n", "B", "perm", "group", "refs", "mask4", "local_h", "ispt", "flat", "starts", "eps", "eps2", "flat_r",
        "ybuf", "ybuf_t", "src",
    )  # fmt: skip

    def __init__(self, fu: _Fused, rows: np.ndarray) -> None:
        perm = np.argsort(fu.body[rows], kind="stable")
        self.perm = perm
        rows = rows[perm]
        #: the canonical row (0..7 tips and directions, 8 + pair) of each sorted row
        self.src = rows
        body = fu.body[rows]
        used, inv = np.unique(body, return_inverse=True)
        n = len(body)
        B = len(used)
        self.n, self.B = n, B
        self.group = np.minimum(rows // N_TIPS, 2)
        self.refs = [fu.refs[int(b)] for b in used]
        self.mask4 = np.ascontiguousarray(fu.mask4[used])
        self.local_h = fu.local_h[rows]
        self.ispt = np.ascontiguousarray(self.local_h[:, 3:])
        self.flat = inv[:, None] * 4 + np.arange(4) + (np.arange(n) * 4 * B)[:, None]
        self.starts = np.searchsorted(inv, np.arange(B))
        self.eps = fu.eps[rows]
        self.eps2 = self.eps * self.eps
        self.flat_r = self.flat.ravel()
        #: scatter buffer of the per-body moments: row i holds omega_i rho_i in its body's 4 columns, zeros
        #: elsewhere (only those entries are ever written), so that ``ybuf_t @ [rho, r]`` is every body's moment
        #: matrix at once. One per row set: a problem (and so its row sets) is used by one thread at a time
        #: (pinocchio's data in ``_Fused`` is shared as well).
        self.ybuf = np.zeros(n * 4 * B)
        self.ybuf_t = self.ybuf.reshape(n, 4 * B).T


class _Fused:
    """Per-problem constants of the fused per-frame evaluation: every candidate row (the 4 fingertips, their 4
    pointing directions, then every correspondence pair's DexH13 taxel) with its body and homogeneous local
    coordinates (w = 1 points, 0 directions), and references to pinocchio's joint placements (read after each
    ``computeJointJacobians``, never looked up again). Row sets are cached by their active pairs (contacts
    persist over many frames).

    One evaluation computes the smoothed objective, IRLS normal equations and exact term values of the terms
    of :mod:`~robopaint_studio.retarget.terms` (a test compares it with :func:`_evaluate`) in about 35 array
    operations: FK + Jacobian once, every row in one product, residuals in the palm frame (where the wrist
    columns of every row Jacobian are constant and the joint columns are pinocchio's as they come), per-body
    moments of the weighted rows and the 22 x 22 normal equations from those; the small regularisers (wrist
    prior, smoothness, coupling) are added to (H, g) analytically in scalar code, without row blocks.

    Internally the wrist unknowns are a twist of the palm in palm axes (``R_p <- R_p Exp(w)``, ``t <- t + R_p
    v``); the objective and its minimiser are the same as with the world-aligned twist of
    :mod:`~robopaint_studio.retarget.frame_state`."""

    def __init__(self, prob: RetargetProblem) -> None:
        kin = prob.kin
        self.kin = kin
        self.model, self.data = kin.model, kin.data
        self.identity = kin._identity_order  # noqa: SLF001
        self.refs = [kin.data.oMi[j] for j in kin._body_list]  # noqa: SLF001
        sets = [kin.tips, kin.tip_dirs, prob.pair_points]
        self.body = np.concatenate([s.body for s in sets]).astype(np.intp)
        n_all = len(self.body)
        local_h = np.zeros((n_all, 4))
        local_h[:, :3] = np.concatenate([s.local for s in sets])
        local_h[:N_TIPS, 3] = 1.0
        local_h[2 * N_TIPS :, 3] = 1.0
        self.local_h = local_h
        self.is_point = np.ascontiguousarray(local_h[:, 3])
        eps = np.full(n_all, EPS_POS)
        eps[N_TIPS : 2 * N_TIPS] = EPS_DIR
        self.eps = eps
        self.mask4 = kin._body_mask[:, None, None, :]  # noqa: SLF001  (B, 1, 1, 22)
        self.q_idx, self.v_idx = kin._q_idx, kin._v_idx  # noqa: SLF001
        self.qp = np.zeros(kin.model.nq)
        self.lo, self.hi = kin.lower, kin.upper
        self.lo_e, self.hi_e = kin.lower + 1e-12, kin.upper - 1e-12  # "at a bound" tests of the active set
        self.base_rows = _Rows(self, np.arange(2 * N_TIPS))
        self._rows: OrderedDict[bytes, _Rows] = OrderedDict()

    def rows(self, active: np.ndarray) -> _Rows:
        key = active.tobytes()
        r = self._rows.get(key)
        if r is None:
            r = _Rows(self, np.concatenate([np.arange(2 * N_TIPS), active + 2 * N_TIPS]))
            self._rows[key] = r
            if len(self._rows) > 512:
                self._rows.popitem(last=False)
        return r

    @staticmethod
    def of(prob: RetargetProblem) -> _Fused:
        fu = getattr(prob, "_fused", None)
        if fu is None:
            fu = _Fused(prob)
            prob._fused = fu  # type: ignore[attr-defined]  # noqa: SLF001
        return fu


class _Plan:
    """The parameter-dependent constants of the per-frame solve (built once per params and problem)."""

    __slots__ = (
        "params", "prob", "coef8", "tac_scale", "tactile", "smooth", "wp", "wr", "wc", "hard", "scale",
        "mu0", "tol", "max_it", "T_off",
    )  # fmt: skip

    def __init__(self, params: Any, prob: RetargetProblem) -> None:
        self.params = params
        self.prob = prob
        lp, ld = float(params.lambda_pos), float(params.lambda_dir)
        self.coef8 = np.concatenate([np.full(N_TIPS, lp / N_TIPS), np.full(N_TIPS, ld / N_TIPS)])
        tw = float(params.tactile_weight)
        self.tactile = tw > 0 and len(prob.glove_flat) > 0
        self.tac_scale = tw / max(prob.tactile_norm, 1.0)
        self.smooth = float(params.smoothness)
        self.wp, self.wr = float(params.wrist_prior_pos), float(params.wrist_prior_rot)
        mode = getattr(params, "coupling_mode", "off")
        self.wc = float(params.coupling) if mode == "soft" else 0.0
        self.hard = mode == "hard"
        self.scale = float(params.hand_scale)
        self.mu0 = float(params.damping)
        self.tol = float(params.tolerance)
        self.max_it = int(params.iterations)
        #: T_gloveWrist_robotWrist of the problem's side (None: identity): the wrist prior's target is
        #: T_meas @ T_off (see :func:`prior_target`)
        self.T_off = _wrist_offset(params, prob.side)


def _wrist_offset(params: Any, side: str) -> np.ndarray | None:
    """The params' glove-wrist -> robot-wrist offset of ``side`` (None: identity, or params without one)."""
    if not getattr(params, "has_wrist_offset", False):
        return None
    return np.asarray(params.T_wrist_offset(side), dtype=np.float64)


def prior_target(pl: _Plan, T_meas: np.ndarray) -> np.ndarray:
    """The wrist prior's target of a frame: the measured wrist ``T_meas`` (4, 4) composed with the plan's
    glove-wrist -> robot-wrist offset (``T_meas`` itself when there is none)."""
    return T_meas if pl.T_off is None else T_meas @ pl.T_off


_PLAN: list[_Plan] = []


def _plan(params: Any, prob: RetargetProblem) -> _Plan:
    """The plan of (params, problem), a one-entry cache (a slider drag re-solves with the same params)."""
    if _PLAN:
        p = _PLAN[0]
        if p.prob is prob and (p.params is params or p.params == params):
            return p
    p = _Plan(params, prob)
    _PLAN[:] = [p]
    return p


if not _PALM_AT_WRIST:  # pragma: no cover - the DexH13 palm frame is the wrist frame rotated
    raise ImportError("the fused solver assumes the palm origin is the wrist origin (T_WRIST_PALM translation 0)")
_T_PALM_WRIST = np.linalg.inv(T_WRIST_PALM)
_DIAG22 = np.arange(NX) * (NX + 1)
#: H.flat indices of the regularisers' entries: the joint diagonal, the wrist block (6 x 6, row-major), the
#: coupling's (j2, j3), (j3, j2) per finger (all distinct, so that one fancy ``+=`` adds them)
_REG_H = np.concatenate(
    [
        np.arange(NQ) * (NX + 1),
        [(NQ + i) * NX + NQ + j for i in range(6) for j in range(6)],
        [x for j in (2, 6, 10, 14) for x in (j * NX + j + 1, (j + 1) * NX + j)],
    ]
)
#: the palm-frame base of the row Jacobians' factored form (see FrameState): wrist columns constant
_BASE_P = np.zeros((4, 3, NX))
_BASE_P[:3, :, NQ + 3 :] = (EPS9 @ np.eye(3)).reshape(3, 3, 3)
_BASE_P[3, :, NQ : NQ + 3] = np.eye(3)


def _pose_reg(Tp: np.ndarray, refs: list[tuple[list, list, float, float]]) -> tuple[list[float], list[float]]:
    """Squared pose regularisers ``wt |t - t_ref|^2 + wr |rot(R R_ref^T)|^2`` of the palm pose ``Tp`` over
    ``refs`` = [(t_ref, R_ref rows, wt, wr), ...] (palm poses; the palm origin is the wrist origin and
    rot(R_p R_pref^T) = rot(R_w R_wref^T)), in scalar code: (values per ref, then g (6) and H (36, row-major)
    of the wrist block w.r.t. the palm-frame twist (v, w): world-axes Gauss-Newton blocks rotated by R_p)."""
    (a00, a01, a02, t0), (a10, a11, a12, t1), (a20, a21, a22, t2) = Tp[:3].tolist()
    vals = []
    gv0 = gv1 = gv2 = gw0 = gw1 = gw2 = 0.0
    ht = 0.0
    h00 = h01 = h02 = h11 = h12 = h22 = 0.0
    for tr_, Rr, wt, wr in refs:
        d0, d1, d2 = t0 - tr_[0], t1 - tr_[1], t2 - tr_[2]
        (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = Rr
        m00 = a00 * b00 + a01 * b01 + a02 * b02  # M = R R_ref^T
        m01 = a00 * b10 + a01 * b11 + a02 * b12
        m02 = a00 * b20 + a01 * b21 + a02 * b22
        m10 = a10 * b00 + a11 * b01 + a12 * b02
        m11 = a10 * b10 + a11 * b11 + a12 * b12
        m12 = a10 * b20 + a11 * b21 + a12 * b22
        m20 = a20 * b00 + a21 * b01 + a22 * b02
        m21 = a20 * b10 + a21 * b11 + a22 * b12
        m22 = a20 * b20 + a21 * b21 + a22 * b22
        r0, r1, r2 = 0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)
        vals.append(wt * (d0 * d0 + d1 * d1 + d2 * d2) + wr * (r0 * r0 + r1 * r1 + r2 * r2))
        w2t, w2r = 2.0 * wt, 2.0 * wr
        gv0 += w2t * d0
        gv1 += w2t * d1
        gv2 += w2t * d2
        ht += w2t
        if wr == 0.0:
            continue
        h = 0.5 * (m00 + m11 + m22)
        # Jr = h I - M / 2 (d r / d world angular velocity); its columns c0, c1, c2
        c00, c01, c02 = h - 0.5 * m00, -0.5 * m10, -0.5 * m20
        c10, c11, c12 = -0.5 * m01, h - 0.5 * m11, -0.5 * m21
        c20, c21, c22 = -0.5 * m02, -0.5 * m12, h - 0.5 * m22
        gw0 += w2r * (c00 * r0 + c01 * r1 + c02 * r2)
        gw1 += w2r * (c10 * r0 + c11 * r1 + c12 * r2)
        gw2 += w2r * (c20 * r0 + c21 * r1 + c22 * r2)
        h00 += w2r * (c00 * c00 + c01 * c01 + c02 * c02)
        h01 += w2r * (c00 * c10 + c01 * c11 + c02 * c12)
        h02 += w2r * (c00 * c20 + c01 * c21 + c02 * c22)
        h11 += w2r * (c10 * c10 + c11 * c11 + c12 * c12)
        h12 += w2r * (c10 * c20 + c11 * c21 + c12 * c22)
        h22 += w2r * (c20 * c20 + c21 * c21 + c22 * c22)
    # to the palm twist: d/dv = R_p^T d/dt, d/dw = R_p^T d/dw_world; H_ww -> R_p^T H R_p (H_vv = ht I unchanged)
    A = ((a00, a10, a20), (a01, a11, a21), (a02, a12, a22))  # columns of R_p
    g = [a[0] * gv0 + a[1] * gv1 + a[2] * gv2 for a in A]
    g += [a[0] * gw0 + a[1] * gw1 + a[2] * gw2 for a in A]
    HA = [
        (
            h00 * a[0] + h01 * a[1] + h02 * a[2],
            h01 * a[0] + h11 * a[1] + h12 * a[2],
            h02 * a[0] + h12 * a[1] + h22 * a[2],
        )
        for a in A
    ]  # HA[j] = H @ column j
    Hw = [[a[0] * b[0] + a[1] * b[1] + a[2] * b[2] for b in HA] for a in A]
    z = 0.0
    hb = [
        ht, z, z, z, z, z,
        z, ht, z, z, z, z,
        z, z, ht, z, z, z,
        z, z, z, *Hw[0],
        z, z, z, *Hw[1],
        z, z, z, *Hw[2],
    ]  # fmt: skip
    return vals, g + hb


def _joint_reg(
    q: np.ndarray, q_prev: list[float] | None, sm: float, wc: float
) -> tuple[float, float, list[float], list[float], list[float]]:
    """Joint smoothness ``sm |q - q_prev|^2`` and soft coupling ``wc sum_fingers (q3 - c(q2))^2`` in scalar code:
    (smoothness value, coupling value, g (16), H diagonal (16, plus 1e-12 so that a joint no term moves stays
    solvable), H off-diagonal (8: (j2, j3), (j3, j2) per finger))."""
    ql = q.tolist()
    if q_prev is not None and sm > 0:
        dq = [a - b for a, b in zip(ql, q_prev, strict=True)]
        v_s = sm * sum(d * d for d in dq)
        w2 = 2.0 * sm
        g = [w2 * d for d in dq]
        hd = [w2 + 1e-12] * NQ
    else:
        v_s = 0.0
        g = [0.0] * NQ
        hd = [1e-12] * NQ
    off = [0.0] * 8
    v_c = 0.0
    if wc > 0:
        w2 = 2.0 * wc
        for k, j in enumerate((2, 6, 10, 14)):
            c3, d = coupling_scalar(ql[j])
            r = ql[j + 1] - c3
            v_c += r * r
            # J row: -d at joint_2, +1 at joint_3
            g[j] -= w2 * d * r
            g[j + 1] += w2 * r
            hd[j] += w2 * d * d
            hd[j + 1] += w2
            off[2 * k] = off[2 * k + 1] = -w2 * d
        v_c *= wc
    return v_s, v_c, g, hd, off


def _retract_palm(Tp: np.ndarray, step: np.ndarray) -> np.ndarray:
    """The palm pose moved by the palm-frame twist ``step[16:22]`` = (v, w): ``R_p Exp(w)``, ``t + R_p v``."""
    v0, v1, v2, wx, wy, wz = step[NQ:].tolist()
    (e00, e01, e02), (e10, e11, e12), (e20, e21, e22) = exp_so3_rows(wx, wy, wz)
    out = []
    for r0, r1, r2, t in Tp[:3].tolist():
        out.append(
            (
                r0 * e00 + r1 * e10 + r2 * e20,
                r0 * e01 + r1 * e11 + r2 * e21,
                r0 * e02 + r1 * e12 + r2 * e22,
                t + r0 * v0 + r1 * v1 + r2 * v2,
            )
        )
    out.append((0.0, 0.0, 0.0, 1.0))
    return np.array(out)


def _solve_core(
    fu: _Fused,
    pl: _Plan,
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
    probe: bool = False,
) -> tuple[np.ndarray, np.ndarray, list[float], int, bool] | tuple:
    """Levenberg-Marquardt on one frame from (q, T_world_wrist); returns (q, T_world_wrist, exact term values
    in ``_TERM_NAMES`` order, iterations, converged). The method of the module docstring; each evaluation is
    split in the objective (FK, residuals, value: every trial point) and the normal equations (only at
    accepted points the solve goes on from)."""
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
    # targets as homogeneous rows [target, is_point] (the canonical row order), gathered in the sorted order
    if active is None:
        R = fu.base_rows
        src = np.empty((2 * N_TIPS, 4))
        coef = pl.coef8.take(R.perm)
    else:
        R = fu.rows(active)
        src = np.empty((2 * N_TIPS + len(pair_pos), 4))  # type: ignore[arg-type]
        src[2 * N_TIPS :, :3] = pair_pos
        if s != 1.0:
            src[2 * N_TIPS :, :3] -= c
            src[2 * N_TIPS :, :3] *= s
            src[2 * N_TIPS :, :3] += c
        coef = np.concatenate([pl.coef8, w * pl.tac_scale]).take(R.src)  # type: ignore[operator]
    src[:N_TIPS, :3] = tip_pos
    src[N_TIPS : 2 * N_TIPS, :3] = tip_dir
    src[:, 3] = fu.is_point[: len(src)]
    tgt_h = src.take(R.src, axis=0)
    B = R.B
    refs, mask4, local_h, flat, eps2 = R.refs, R.mask4, R.local_h, R.flat, R.eps2
    flat_r, ybuf, ybuf_t = R.flat_r, R.ybuf, R.ybuf_t
    coef_eps = float(coef @ R.eps)
    # -- regularisers: constant diagonal of H, pose references (palm poses)
    sm = pl.smooth if q_prev is not None and T_prev is not None else 0.0
    wp, wr, wc = pl.wp, pl.wr, pl.wc
    q_prev_l = q_prev.tolist() if sm > 0 else None  # type: ignore[union-attr]
    prior_on = wp > 0 or wr > 0
    pose_refs = []
    if prior_on:
        T_pr = prior_target(pl, T_meas)
        pose_refs.append((T_pr[:3, 3].tolist(), (T_pr[:3, :3] @ _R_WRIST_PALM).tolist(), wp, wr))
    if sm > 0:
        pose_refs.append((T_prev[:3, 3].tolist(), (T_prev[:3, :3] @ _R_WRIST_PALM).tolist(), sm, sm))  # type: ignore[index]
    hard = pl.hard
    model, data, identity = fu.model, fu.data, fu.identity
    cJJ = pin.computeJointJacobians
    no_reg = [0.0] * 42

    def objective(q: np.ndarray, Tp: np.ndarray) -> tuple:
        """FK at (q, palm pose Tp), palm-frame residuals, the smoothed objective and the regularisers'
        values and normal-equation entries: the state :func:`normal_equations` needs."""
        if hard:
            q_eff = q.copy()
            c3h, slope_h = coupling_value_and_slope(q[J2_IDX])
            q_eff[J3_IDX] = c3h
        else:
            q_eff, slope_h = q, None
        if identity:
            cJJ(model, data, q_eff)
        else:
            qp = fu.qp
            qp[fu.q_idx] = q_eff
            cJJ(model, data, qp)
        Hb = np.array([r.homogeneous for r in refs])  # palm-frame body placements
        rho = (local_h @ Hb.reshape(4 * B, 4).T).take(flat)  # (n, 4): [p_i (palm frame), is_point]
        # [target, is_point] @ A = R_p^T (target - is_point t_p), as rows: A = [R_p; -t_p^T R_p] (scalar code)
        (a0, a1, a2, t0), (a3, a4, a5, t1), (a6, a7, a8, t2) = Tp[:3].tolist()
        A = np.array(
            [
                (a0, a1, a2),
                (a3, a4, a5),
                (a6, a7, a8),
                (-t0 * a0 - t1 * a3 - t2 * a6, -t0 * a1 - t1 * a4 - t2 * a7, -t0 * a2 - t1 * a5 - t2 * a8),
            ]
        )
        r = rho[:, :3] - tgt_h @ A  # R_p^T (P_world - target)
        rr = (r * r) @ _ONES3
        sq = np.sqrt(rr + eps2)
        f = float(coef @ sq) - coef_eps
        if pose_refs:
            vals, reg = _pose_reg(Tp, pose_refs)
        else:
            vals, reg = [], no_reg
        v_prior = vals[0] if prior_on else 0.0
        v_smooth, v_coup, gq, hd, off = _joint_reg(q, q_prev_l, sm, wc)
        if sm > 0:
            v_smooth += vals[-1]
        reg = (gq + reg[:6], hd + reg[6:] + off)
        f += v_prior + v_smooth + v_coup
        return f, rho, r, rr, sq, slope_h, reg, (v_prior, v_smooth, v_coup)

    def normal_equations(state: tuple) -> tuple[np.ndarray, np.ndarray]:
        """IRLS / Gauss-Newton (H, g) at an evaluated state (pinocchio's data still holds its FK)."""
        _, rho, r, _, sq, slope_h, reg, _ = state
        J6 = data.J if identity else data.J[:, fu.v_idx]
        Z = np.concatenate([rho, r], axis=1)
        ybuf[flat_r] = (rho * (coef / sq)[:, None]).ravel()
        M = (ybuf_t @ Z).reshape(B, 4, 7)  # per body: sum_i omega_i rho_i [rho_i, r_i]^T
        base = _BASE_P.copy()
        base[:3, :, :NQ] = (EPS9 @ J6[3:]).reshape(3, 3, NQ)
        base[3, :, :NQ] = J6[:3]
        G = base * mask4
        if hard:
            G[..., J2_IDX] += G[..., J3_IDX] * slope_h
            G[..., J3_IDX] = 0.0
        Gf = G.reshape(B * 12, NX)
        H = Gf.T @ np.matmul(M[:, :, :4], G.reshape(B, 4, 3 * NX)).reshape(B * 12, NX)
        g = Gf.T @ M[:, :, 4:].reshape(-1)
        # regularisers (squared norms, Gauss-Newton: H += 2 w J^T J, g += 2 w J^T r)
        g += reg[0]
        H.flat[_REG_H] += reg[1]
        return H, g

    lo, hi, lo_e, hi_e = fu.lo, fu.hi, fu.lo_e, fu.hi_e
    Tp = T @ T_WRIST_PALM
    st = objective(q, Tp)
    f = st[0]
    H, g = normal_equations(st)
    if probe:  # tests: the smoothed objective, normal equations (palm twist), the state, the evaluators
        return f, H, g, st, objective, normal_equations
    mu = pl.mu0
    tol2 = pl.tol * pl.tol
    max_it = pl.max_it
    converged = False
    it = 0
    last_dec = 0.0
    while it < max_it:
        it += 1
        # projected-Newton active set on the joint box (joints at a bound whose gradient pushes outward)
        fixed = None
        if hard or (q <= lo_e).any() or (q >= hi_e).any():
            gq = g[:NQ]
            fixed = ((q <= lo_e) & (gq > 0.0)) | ((q >= hi_e) & (gq < 0.0))
            if hard:
                fixed[J3_IDX] = True
            if not fixed.any():
                fixed = None
        if fixed is not None:
            free = np.flatnonzero(np.concatenate([~fixed, _TRUE6]))
            Hu = H[np.ix_(free, free)]
            gf = g[free]
        else:
            free = None
            Hu, gf = H, g
        Hf = Hu.copy()
        Hf.flat[:: len(gf) + 1] *= 1.0 + mu
        step_f = _spd_solve(Hf, gf)
        # predicted decrease of the (undamped) model; too small: converged without evaluating the step
        pred = float(gf @ step_f) - 0.5 * float(step_f @ (Hu @ step_f))
        if pred <= rel_tol * f + ABS_TOL:
            converged = True
            break
        if free is None:
            step = -step_f
        else:
            step = np.zeros(NX)
            step[free] = -step_f
        q_new = np.minimum(np.maximum(q + step[:NQ], lo), hi)
        if hard:
            q_new[J3_IDX] = q[J3_IDX]
        Tp_new = _retract_palm(Tp, step)
        st_new = objective(q_new, Tp_new)
        f_new = st_new[0]
        if f_new <= f:
            decrease = f - f_new
            q, Tp, f, st = q_new, Tp_new, f_new, st_new
            tol_f = rel_tol * f + ABS_TOL
            # converged: a tiny step or decrease, or (IRLS converges linearly) the next decrease extrapolated
            # from the last two, dec_k^2 / dec_(k-1), below the tolerance: skips the normal equations of a step
            # the predicted-decrease test would have refused
            if float(step @ step) < tol2 or decrease <= tol_f or decrease * decrease <= tol_f * last_dec:
                converged = True
                break
            last_dec = decrease
            mu = max(mu * (1.0 / 3.0), 1e-12)
            H, g = normal_equations(st)
        else:
            mu = max(mu, 1e-6) * 8.0
            if mu > 1e8:  # no descent left: stationary to working precision
                converged = True
                break
    cn = coef * np.sqrt(st[3])
    tv = np.bincount(R.group, cn, minlength=3)
    values = [float(tv[0]), float(tv[1]), float(tv[2]), *st[7]]
    if hard:
        q = q.copy()
        q[J3_IDX] = coupling_value_and_slope(q[J2_IDX])[0]
    return q, Tp @ _T_PALM_WRIST, values, it, converged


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
        q[J3_IDX] = coupling_value_and_slope(q[J3_IDX - 1])[0]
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


def _losses_dict(values: list[float]) -> dict[str, float]:
    out = dict(zip(_TERM_NAMES, values, strict=True))
    out["total"] = float(sum(values))
    return out


def solve_frame(
    inputs: FrameInputs,
    params: Any,
    *,
    warm_start: FrameSolution | None = None,
) -> FrameSolution:
    """Retarget one frame.

    ``warm_start``: the solution of the previous frame (t - 1): the initial guess (its joints; its wrist
    correction applied to this frame's measured wrist) and the smoothness term's reference. None: joints at
    0 (clipped to the limits), the measured wrist, no smoothness.
    """
    prob = inputs.problem
    fu = _Fused.of(prob)
    pl = _plan(params, prob)
    T_meas = np.asarray(inputs.T_world_wrist, dtype=np.float64)
    w = None
    if pl.tactile:
        w = inputs.pair_w if inputs.pair_w is not None else pair_weights(inputs.pair_force, prob, params)
    q0, T0, q_prev, T_prev = _warm_start(fu.kin.lower, fu.kin.upper, T_meas, warm_start, pl.hard)
    if warm_start is None and pl.T_off is not None:
        T0 = prior_target(pl, T_meas)  # a cold start at the offset wrist
    rel_tol = REL_TOL if warm_start is not None else REL_TOL * 1e-2  # a cold start has far to go
    q, T, values, it, conv = _solve_core(
        fu, pl, inputs.tip_pos, inputs.tip_dir, inputs.pair_pos, w, T_meas, q0, T0, q_prev, T_prev, rel_tol
    )
    q_step = None if q_prev is None else q - q_prev
    return FrameSolution(q, T, _losses_dict(values), it, conv, T_meas, q_step)


# ---------------------------------------------------------------------------------------------------------------
# Episodes


def _is_cancelled(cancel: threading.Event | Callable[[], bool] | None) -> bool:
    if cancel is None:
        return False
    if isinstance(cancel, threading.Event):
        return cancel.is_set()
    return bool(cancel())


def solve_episode(
    inputs: EpisodeInputs,
    params: Any,
    *,
    progress: Callable[[int, int], Any] | None = None,
    cancel: threading.Event | Callable[[], bool] | None = None,
    cache: SolutionCache | None = DEFAULT_CACHE,
    progress_every: int = 10,
) -> EpisodeSolution:
    """Retarget every frame in order, each warm-started from (and smoothed to) the previous one.

    ``progress(i, n)`` is called every ``progress_every`` frames and at the end (i = frames done);
    ``cancel`` (an Event or a callable) is polled every frame: when set, the frames solved so far are
    returned with ``cancelled=True`` (never cached). Complete results are cached by
    (``inputs.key``, ``params.hash()``) in ``cache`` (None: no caching); a hit is returned as is.
    """
    import time

    ph = _params_hash(params)
    if cache is not None:
        hit = cache.get(inputs.key, ph)
        if hit is not None:
            if progress is not None:
                progress(hit.n_solved, len(inputs))
            return hit
    n = len(inputs)
    t0 = time.perf_counter()
    Qs = np.zeros((n, NQ))
    Ts = np.tile(np.eye(4), (n, 1, 1))
    losses = {k: np.full(n, np.nan) for k in [*_TERM_NAMES, "total"]}
    iters = np.zeros(n, dtype=np.int64)
    conv = np.zeros(n, dtype=bool)
    W = None
    if params.tactile_weight > 0 and len(inputs.problem.glove_flat):
        W = pair_weights(inputs.pair_force, inputs.problem, params)
    prev: FrameSolution | None = None
    done = 0
    cancelled = False
    for i in range(n):
        if _is_cancelled(cancel):
            cancelled = True
            break
        sol = solve_frame(inputs.frame(i, None if W is None else W[i]), params, warm_start=prev)
        Qs[i] = sol.q
        Ts[i] = sol.T_world_wrist
        for k, v in sol.losses.items():
            losses[k][i] = v
        iters[i] = sol.iterations
        conv[i] = sol.converged
        prev = sol
        done = i + 1
        if progress is not None and (done % progress_every == 0):
            progress(done, n)
    if progress is not None and done % progress_every != 0:
        progress(done, n)
    out = EpisodeSolution(
        inputs.key,
        ph,
        Qs,
        Ts,
        losses,
        iters,
        conv,
        done,
        cancelled,
        inputs.T_world_wrist.copy(),
        time.perf_counter() - t0,
    )
    if cache is not None and not cancelled:
        cache.put(out)
    return out
