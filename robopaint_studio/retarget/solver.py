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

Evaluation: one pinocchio ``computeJointJacobians`` per trial point (pinocchio stays the kinematics: ours or
a vendor URDF), then the compiled kernels of :mod:`~robopaint_studio.retarget.kernels` build every fingertip,
direction and tactile row's residual in the palm frame (where the wrist columns of every row Jacobian are
simple), the objective, the IRLS normal equations and the regularisers in one pass, and take each damped,
bounded step. Internally the wrist twist is in palm axes; the objective, and so the solution, are those of
:mod:`~robopaint_studio.retarget.terms` (a test compares both evaluations).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from robopaint_studio.models.dexh13 import T_WRIST_PALM, DexH13Model
from robopaint_studio.models.glove import GLOVE_JOINT_NAMES, GloveModel
from robopaint_studio.retarget import kernels
from robopaint_studio.retarget.frame_state import (
    _PALM_AT_WRIST,
    _R_WRIST_PALM,
    J2_IDX,
    J3_IDX,
    NQ,
    NX,
    FrameState,
    HandKinematics,
    PointLayout,
    coupling_value_and_slope,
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
        name, wrist poses, per-taxel tactile (normal component) of the correspondence's pads. A frame whose
        joints or wrist pose are not finite (a NaN, a quaternion of zero length) takes the last good frame's
        (the episode's anomalies name those frames); non-finite forces count as no contact."""
        hand = episode.hands[problem.side]
        sel = slice(None) if frames is None else frames
        where = f"{getattr(episode, 'path', 'episode')}:{hand.paths.joints}"
        Q = _carry_forward(hand.joints_by_name(list(GLOVE_JOINT_NAMES), sel), where, "joint angles")
        where = f"{getattr(episode, 'path', 'episode')}:{hand.paths.handpose}"
        T = _carry_forward(hand.T_world_wrist(sel), where, "wrist poses")
        force = None
        if hand.tactile_layout is not None and problem.correspondence is not None:
            from robopaint_studio.retarget.tactile import gather_glove_forces

            corr = problem.correspondence
            pads = [p for p in dict.fromkeys(corr.glove_pad.tolist()) if p in hand.tactile_layout.names]
            per_pad = hand.tactile(sel, pads=pads)
            force = np.nan_to_num(np.abs(gather_glove_forces(per_pad, problem.correspondence)[..., 2]),
                                  nan=0.0, posinf=0.0, neginf=0.0)  # fmt: skip
        k = key if key is not None else f"{getattr(episode, 'path', 'episode')}:{problem.side}:{sel}"
        return cls.from_arrays(problem, Q, T, force, key=k)


def _carry_forward(rows: np.ndarray, where: str, what: str) -> np.ndarray:
    """``rows`` (n, ...) with every non-finite row replaced by the last finite one before it (the first finite
    one for leading rows): the solver's linear algebra must never meet a NaN. ``RetargetInputError`` (naming
    ``where``, the file and HDF5 path) when no row is finite."""
    good = np.isfinite(rows.reshape(len(rows), -1)).all(axis=1)
    if good.all():
        return rows
    if not good.any():
        from .pipeline import RetargetInputError

        raise RetargetInputError(f"{where}: no frame has finite {what} (expected at least one)")
    rows = rows.copy()
    first = int(np.argmax(good))
    rows[:first] = rows[first]
    for i in range(first + 1, len(rows)):
        if not good[i]:
            rows[i] = rows[i - 1]
    return rows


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


_TERM_NAMES = ["tip_position", "tip_direction", "tactile", "wrist_prior", "smoothness", "coupling"]


class _Rows:
    """The kernel arrays of one row set (4 tips, 4 directions, then the active pairs), restricted to the
    bodies those rows sit on and sorted by body: ``perm`` (n,) the canonical row of each sorted row among the
    8 tip rows, ``src`` the canonical row (0..7 tips and directions, 8 + pair) of each sorted row, ``group``
    (n,) its term (0 tips, 1 directions, 2 tactile), ``refs`` pinocchio's placements of the used bodies,
    ``row_body`` (n,) each row's used body, ``anc`` (B, 4) the ancestor joint columns of each used body (-1
    padded), ``local_h`` (n, 4) homogeneous local coordinates, ``eps2`` (n,) the smoothing of each norm."""

    __slots__ = ("n", "B", "perm", "src", "group", "refs", "row_body", "anc", "local_h", "eps2")

    def __init__(self, fu: _Fused, rows: np.ndarray) -> None:
        perm = np.argsort(fu.body[rows], kind="stable")
        self.perm = perm
        rows = rows[perm]
        self.src = rows
        used, inv = np.unique(fu.body[rows], return_inverse=True)
        self.n, self.B = len(rows), len(used)
        self.group = np.minimum(rows // N_TIPS, 2).astype(np.int64)
        self.refs = [fu.refs[int(b)] for b in used]
        self.row_body = inv.astype(np.int64)
        self.anc = fu.anc[used]
        self.local_h = np.ascontiguousarray(fu.local_h[rows])
        self.eps2 = fu.eps[rows] ** 2


class _Fused:
    """Per-problem constants of the per-frame evaluation: every candidate row (the 4 fingertips, their 4
    pointing directions, then every correspondence pair's DexH13 taxel) with its body and homogeneous local
    coordinates (w = 1 points, 0 directions), each body's ancestor joints, and references to pinocchio's joint
    placements (read after each ``computeJointJacobians``, never looked up again). Row sets are cached by their
    active pairs (contacts persist over many frames). One problem (its pinocchio data) serves one thread at a
    time."""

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
        #: (B, 4) the ancestor joint columns of every body, -1 padded (a finger chain has at most 4)
        self.anc = np.full((len(kin._body_list), 4), -1, dtype=np.int64)  # noqa: SLF001
        for b, m in enumerate(kin._body_mask[:, :NQ]):  # noqa: SLF001
            cols = np.flatnonzero(m)
            if len(cols) > 4:
                raise ValueError("the solver's kernels take at most 4 joints between the palm and a tactile link")
            self.anc[b, : len(cols)] = cols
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
_NO_SLOPE = np.zeros(4)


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
) -> tuple:
    """Levenberg-Marquardt on one frame from (q, T_world_wrist); returns (q, T_world_wrist, exact term values
    in ``_TERM_NAMES`` order, iterations, converged). The method of the module docstring: pinocchio's FK and
    Jacobians per trial point, the objective and normal equations in :func:`kernels.evaluate`, each step in
    :func:`kernels.lm_step`. ``probe`` (tests): return (f, H, g) at the start point (palm twist)."""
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
        R = fu.base_rows
        src = np.empty((2 * N_TIPS, 3))
        coef = pl.coef8.take(R.perm)
    else:
        R = fu.rows(active)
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
    reg_R[0] = T_pr[:3, :3] @ _R_WRIST_PALM
    reg_w[0] = pl.wp, pl.wr
    if sm > 0:
        reg_t[1] = T_prev[:3, 3]  # type: ignore[index]
        reg_R[1] = T_prev[:3, :3] @ _R_WRIST_PALM  # type: ignore[index]
        reg_w[1] = sm, sm
    else:
        reg_R[1] = reg_R[0]
    q_ref = q_prev if sm > 0 else q
    hard, wc = pl.hard, pl.wc
    model, data, identity, refs = fu.model, fu.data, fu.identity, R.refs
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
            qp = fu.qp
            qp[fu.q_idx] = q_eff
            cJJ(model, data, qp)
            J6 = data.J[:, fu.v_idx]
        Hb = np.array([r.homogeneous for r in refs])  # palm-frame body placements
        return evaluate(Hb, J6, *rows, Tp, q, slope, hard, reg_t, reg_R, reg_w, q_ref, sm, wc, H, g, vals)

    q = q.copy()
    Tp = T @ T_WRIST_PALM
    H, g, vals = np.empty((NX, NX)), np.empty(NX), np.empty(6)
    f = objective(q, Tp, H, g, vals)
    if probe:
        return f, H, g
    H2, g2, vals2 = np.empty((NX, NX)), np.empty(NX), np.empty(6)
    q_new, Tp_new = np.empty(NQ), np.empty((4, 4))
    lo, hi = fu.lo, fu.hi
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
