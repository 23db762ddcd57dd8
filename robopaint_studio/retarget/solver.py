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
to this frame's measurement. Stops when the update's norm falls below ``tolerance`` or the objective's
relative decrease does, or after ``iterations``.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.linalg import get_lapack_funcs

from robopaint_studio.models.dexh13 import DexH13Model
from robopaint_studio.models.glove import GLOVE_JOINT_NAMES, GloveModel
from robopaint_studio.retarget.frame_state import (
    J3_IDX,
    NQ,
    NX,
    FrameState,
    HandKinematics,
    PointLayout,
    PointSet,
    coupling_value_and_slope,
    retract_wrist,
)
from robopaint_studio.retarget.keypoints import GloveFrames, GloveKeypointModel
from robopaint_studio.retarget.terms import (
    MIN_PAIR_WEIGHT,
    FrameTargets,
    RobustPointTerm,
    RobustRows,
    terms_from_params,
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
_posv = get_lapack_funcs("posv", (np.zeros((2, 2)),))


def _spd_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve the damped normal equations (SPD) by Cholesky (LAPACK posv); least squares if not SPD."""
    _, x, info = _posv(A, b, lower=False, overwrite_a=True, overwrite_b=False)
    if info != 0:
        return np.linalg.lstsq(A, b, rcond=None)[0]
    return x


_TERM_NAMES = ["tip_position", "tip_direction", "tactile", "wrist_prior", "smoothness", "coupling"]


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
    kin = prob.kin
    s = float(params.hand_scale)
    T_meas = np.asarray(inputs.T_world_wrist, dtype=np.float64)
    c = T_meas[:3, 3]
    tip_pos = inputs.tip_pos if s == 1.0 else c + s * (inputs.tip_pos - c)
    # active tactile pairs
    points: PointSet = kin.tips
    tac_pos = np.zeros((0, 3))
    tac_w = np.zeros(0)
    if params.tactile_weight > 0 and len(prob.glove_flat):
        w = inputs.pair_w if inputs.pair_w is not None else pair_weights(inputs.pair_force, prob, params)
        active = np.flatnonzero(w > MIN_PAIR_WEIGHT)
        if len(active):
            points = PointSet.concat(kin.tips, prob.pair_points.take(active))
            tac_pos = inputs.pair_pos[active]
            if s != 1.0:
                tac_pos = c + s * (tac_pos - c)
            tac_w = w[active]
    hard = params.coupling_mode == "hard"
    lo, hi = kin.lower, kin.upper
    if warm_start is not None:
        q = np.asarray(warm_start.q, dtype=np.float64)
        if warm_start.q_step is not None and EXTRAPOLATE:
            q = q + warm_start.q_step
        q = np.clip(q, lo, hi)
        T_prev = np.asarray(warm_start.T_world_wrist, dtype=np.float64)
        Tm_prev = warm_start.T_measured
        if Tm_prev is not None:
            # carry the previous correction T_meas_prev^-1 T_prev over to this frame's measurement
            R_c = Tm_prev[:3, :3].T @ T_prev[:3, :3]
            t_c = Tm_prev[:3, :3].T @ (T_prev[:3, 3] - Tm_prev[:3, 3])
            T = np.eye(4)
            T[:3, :3] = T_meas[:3, :3] @ R_c
            T[:3, 3] = T_meas[:3, :3] @ t_c + c
        else:
            T = T_prev.copy()
        q_prev = np.asarray(warm_start.q, dtype=np.float64)
    else:
        q = np.clip(np.zeros(NQ), lo, hi)
        T = T_meas.copy()
        T_prev = None
        q_prev = None
    if hard:
        q[J3_IDX] = coupling_value_and_slope(q[J3_IDX - 1])[0]
        q = np.clip(q, lo, hi)
    tg = FrameTargets(tip_pos, inputs.tip_dir, tac_pos, tac_w, prob.tactile_norm, T_meas, q_prev, T_prev)
    all_terms = terms_from_params(params)
    layout = kin.layout(points)
    robust = RobustRows(all_terms, tg, layout.n_points, layout.n_dirs)
    terms = [t for t in all_terms if not isinstance(t, RobustPointTerm)]

    f, H, g, values = _evaluate(kin, q, T, layout, robust, terms, tg, hard)
    mu = float(params.damping)
    tol = float(params.tolerance)
    max_it = int(params.iterations)
    converged = False
    it = 0
    rel_tol = REL_TOL if warm_start is not None else REL_TOL * 1e-2  # a cold start has far to go
    while it < max_it:
        it += 1
        # projected-Newton active set on the joint box
        gq = g[:NQ]
        fixed = ((q <= lo + 1e-12) & (gq > 0.0)) | ((q >= hi - 1e-12) & (gq < 0.0))
        if hard:
            fixed[J3_IDX] = True
        if fixed.any():
            free = np.flatnonzero(np.concatenate([~fixed, _TRUE6]))
            Hu = H[np.ix_(free, free)]
            gf = g[free]
        else:
            free = None
            Hu, gf = H, g
        Hf = Hu.copy()
        Hf.flat[:: len(gf) + 1] *= 1.0 + mu
        Hf.flat[:: len(gf) + 1] += 1e-12
        step_f = _spd_solve(Hf, gf)
        # predicted decrease of the (undamped) model; too small: converged without evaluating the step
        pred = float(gf @ step_f) - 0.5 * float(step_f @ Hu @ step_f)
        if pred <= rel_tol * f + ABS_TOL:
            converged = True
            break
        if free is None:
            step = -step_f
        else:
            step = np.zeros(NX)
            step[free] = -step_f
        q_new = np.clip(q + step[:NQ], lo, hi)
        if hard:
            q_new[J3_IDX] = q[J3_IDX]
        T_new = retract_wrist(T, step[NQ : NQ + 3], step[NQ + 3 :])
        f_new, H_new, g_new, values_new = _evaluate(kin, q_new, T_new, layout, robust, terms, tg, hard)
        if f_new <= f:
            decrease = f - f_new
            q, T, f, H, g, values = q_new, T_new, f_new, H_new, g_new, values_new
            mu = max(mu * (1.0 / 3.0), 1e-12)
            if float(step @ step) < tol * tol or decrease <= rel_tol * f + ABS_TOL:
                converged = True
                break
        else:
            mu = max(mu, 1e-6) * 8.0
            if mu > 1e8:  # no descent left: stationary to working precision
                converged = True
                break
    if hard:
        q = q.copy()
        q[J3_IDX] = coupling_value_and_slope(q[J3_IDX - 1])[0]
    q_step = None if q_prev is None else q - q_prev
    return FrameSolution(q, T, _losses(values, robust), it, converged, T_meas, q_step)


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
