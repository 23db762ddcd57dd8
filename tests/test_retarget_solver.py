"""The retargeting objective and solver: analytic Jacobians vs finite differences, recovery of reachable
targets (made by DexH13 FK, bypassing the glove), hard joint bounds, smoothing, cancellation, caching, and the
glove keypoint precompute."""

from __future__ import annotations

import threading
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robopaint_studio.models.dexh13 import T_WRIST_PALM, DexH13Model, coupled_joint3
from robopaint_studio.models.frames import T_WRIST_BASE
from robopaint_studio.models.glove import GLOVE_JOINT_NAMES, GloveModel
from robopaint_studio.retarget.frame_state import NQ, NX, FrameState, HandKinematics, PointSet, retract_wrist
from robopaint_studio.retarget.keypoints import GLOVE_TIP_PADS, GloveKeypointModel
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.solver import (
    EpisodeInputs,
    RetargetProblem,
    SolutionCache,
    _evaluate,
    solve_episode,
    solve_frame,
)
from robopaint_studio.retarget.terms import (
    CouplingTerm,
    FrameTargets,
    RobustPointTerm,
    RobustRows,
    SmoothnessTerm,
    TactileTerm,
    TipDirectionTerm,
    TipPositionTerm,
    WristPriorTerm,
    accumulate_result,
)


@pytest.fixture(scope="module")
def dex() -> DexH13Model:
    return DexH13Model.load(side="right")


@pytest.fixture(scope="module")
def kin(dex: DexH13Model) -> HandKinematics:
    return HandKinematics(dex)


@pytest.fixture(scope="module")
def problem(dex: DexH13Model) -> RetargetProblem:
    """Identity-like correspondence on every 3rd DexH13 taxel: the 'glove' taxels are the DexH13 taxels."""
    sel = np.arange(0, 1140, 3)
    return RetargetProblem(dex, SimpleNamespace(glove_flat=sel, dex_flat=sel, weight=np.ones(len(sel))))


def random_pose(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    T[:3, 3] = rng.normal(scale=0.3, size=3)
    return T


def smooth_trajectory(dex: DexH13Model, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(n, 16) joints well inside the limits and (n, 4, 4) wrists, smooth in time."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)[:, None]
    lo, hi = dex.lower, dex.upper
    ph, fr = rng.uniform(0, 2 * np.pi, 16), rng.uniform(0.5, 1.5, 16)
    Q = lo + (hi - lo) * (0.5 + 0.4 * np.sin(2 * np.pi * fr * t + ph))
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 3] = np.concatenate([0.3 + 0.05 * np.sin(2 * np.pi * t), 0.1 * np.cos(2 * np.pi * t), 0.2 + 0 * t], 1)
    rv = np.concatenate([0.3 * np.sin(2 * np.pi * t), 0.2 * t, 0.1 + 0 * t], 1)
    T[:, :3, :3] = Rotation.from_rotvec(rv).as_matrix()
    return Q, T


def reachable_inputs(
    problem: RetargetProblem,
    Q: np.ndarray,
    T: np.ndarray,
    *,
    key: str,
    contact: float = 1.0,
    params: RetargetParams | None = None,
):
    """Targets by FK of the DexH13 at joints Q and robot wrists T; the measured (glove) wrists are
    ``T @ T_offset^-1`` with the glove-wrist -> robot-wrist offset of ``params`` (default: the defaults'), so
    that the wrist prior's target ``T_meas @ T_offset`` is the true robot wrist."""
    fk = problem.kin.batch_forward(Q, T)
    P = len(problem.dex_flat)
    force = np.zeros((len(Q), P))
    force[:, : P // 3] = contact  # a third of the pairs in firm contact
    T_off = (params if params is not None else RetargetParams()).T_wrist_offset(problem.side)
    T_meas = T @ np.linalg.inv(T_off)
    return (
        EpisodeInputs(problem, key, fk["tip_pos"], fk["tip_dir"], fk["taxels"][:, problem.dex_flat], force, T_meas),
        fk,
    )


# ---------------------------------------------------------------------------------------------------------------
# Kinematics


def test_frame_state_matches_model_fk(dex: DexH13Model, kin: HandKinematics) -> None:
    rng = np.random.default_rng(1)
    q = rng.uniform(dex.lower, dex.upper)
    T = random_pose(rng)
    out = kin.forward(q, T)
    T_wp = T @ T_WRIST_PALM
    tips = dex.tip_poses(q)
    np.testing.assert_allclose(out["tip_pos"], tips[:, :3, 3] @ T_wp[:3, :3].T + T_wp[:3, 3], atol=1e-12)
    tax = dex.taxel_positions(q)
    np.testing.assert_allclose(out["taxels"], tax @ T_wp[:3, :3].T + T_wp[:3, 3], atol=1e-12)
    pads = dex.frame_poses(q, [f"right_{p}" for p in HandKinematics.DISTAL_PADS])
    np.testing.assert_allclose(out["tip_dir"], pads[:, :3, 1] @ T_wp[:3, :3].T, atol=1e-12)


def _fd_state(kin, q, T, layout, hard=False):
    return FrameState(kin, q, T, layout, hard_coupling=hard)


def _perturbed(q: np.ndarray, T: np.ndarray, k: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    dx = np.zeros(NX)
    dx[k] = h
    return q + dx[:NQ], retract_wrist(T, dx[NQ : NQ + 3], dx[NQ + 3 :])


@pytest.mark.parametrize("hard", [False, True])
def test_point_and_direction_jacobians_match_finite_differences(kin: HandKinematics, hard: bool) -> None:
    rng = np.random.default_rng(2)
    q = rng.uniform(kin.lower + 0.05, kin.upper - 0.05)
    T = random_pose(rng)
    layout = kin.layout(PointSet.concat(kin.tips, kin.taxels.take(rng.choice(kin.n_taxels, 40, replace=False))))
    st = _fd_state(kin, q, T, layout, hard)
    h = 1e-6
    J_fd = np.zeros_like(st.J)
    for k in range(NX):
        qp, Tp = _perturbed(q, T, k, h)
        qm, Tm = _perturbed(q, T, k, -h)
        J_fd[..., k] = (_fd_state(kin, qp, Tp, layout, hard).P - _fd_state(kin, qm, Tm, layout, hard).P) / (2 * h)
    err = np.linalg.norm(J_fd - st.J) / np.linalg.norm(st.J)
    assert err < 1e-6


def _targets(kin: HandKinematics, rng: np.random.Generator, n_pairs: int) -> tuple[FrameTargets, object]:
    tg = FrameTargets(
        tip_pos=rng.normal(scale=0.2, size=(4, 3)),
        tip_dir=rng.normal(size=(4, 3)),
        tac_pos=rng.normal(scale=0.2, size=(n_pairs, 3)),
        tac_w=rng.uniform(0.1, 1.0, n_pairs),
        tac_norm=100.0,
        T_meas=random_pose(rng),
        q_prev=rng.uniform(kin.lower, kin.upper),
        T_prev=random_pose(rng),
    )
    return tg, tg


ALL_TERMS = [
    TipPositionTerm(1.0),
    TipDirectionTerm(0.3),
    TactileTerm(2.0),
    WristPriorTerm(0.5, 0.7),
    SmoothnessTerm(0.2),
    CouplingTerm(0.9),
]


@pytest.mark.parametrize("term", ALL_TERMS, ids=lambda t: t.name)
def test_term_jacobians_match_finite_differences(kin: HandKinematics, term) -> None:
    rng = np.random.default_rng(3)
    n_pairs = 25
    tg, _ = _targets(kin, rng, n_pairs)
    q = rng.uniform(kin.lower + 0.05, kin.upper - 0.05)
    T = random_pose(rng)
    layout = kin.layout(PointSet.concat(kin.tips, kin.taxels.take(rng.choice(kin.n_taxels, n_pairs, replace=False))))
    res = term.compute(_fd_state(kin, q, T, layout), tg)
    assert res is not None
    h = 1e-6
    J_fd = np.zeros_like(res.J)
    for k in range(NX):
        qp, Tp = _perturbed(q, T, k, h)
        qm, Tm = _perturbed(q, T, k, -h)
        rp = term.compute(_fd_state(kin, qp, Tp, layout), tg).r
        rm = term.compute(_fd_state(kin, qm, Tm, layout), tg).r
        J_fd[..., k] = (rp - rm) / (2 * h)
    err = np.linalg.norm(J_fd - res.J) / np.linalg.norm(res.J)
    assert err < 1e-5, f"{term.name}: relative Jacobian error {err:.2e}"


def test_normal_equations_are_the_objective_gradient(kin: HandKinematics) -> None:
    """The solver's IRLS gradient g (fused robust rows + sparse regulariser fast paths) is the gradient of the
    smoothed objective it reports, and the fast paths add the same H as the generic accumulation."""
    rng = np.random.default_rng(4)
    n_pairs = 30
    tg, _ = _targets(kin, rng, n_pairs)
    q = rng.uniform(kin.lower + 0.05, kin.upper - 0.05)
    T = random_pose(rng)
    layout = kin.layout(PointSet.concat(kin.tips, kin.taxels.take(rng.choice(kin.n_taxels, n_pairs, replace=False))))
    robust = RobustRows(ALL_TERMS, tg, layout.n_points, layout.n_dirs)
    others = [t for t in ALL_TERMS if not isinstance(t, RobustPointTerm)]
    f, H, g, values = _evaluate(kin, q, T, layout, robust, others, tg, False)
    values.update(robust.values(values.pop("_robust_r")))
    st = _fd_state(kin, q, T, layout)
    H2, g2 = np.zeros((NX, NX)), np.zeros(NX)
    for t in ALL_TERMS:
        accumulate_result(t.compute(st, tg), H2, g2)
    np.testing.assert_allclose(H, H2, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(g, g2, rtol=1e-10, atol=1e-14)
    for t in ALL_TERMS:
        assert values[t.name] == pytest.approx(t.compute(st, tg).value, rel=1e-12)
    h = 1e-6
    g_fd = np.zeros(NX)
    for k in range(NX):
        qp, Tp = _perturbed(q, T, k, h)
        qm, Tm = _perturbed(q, T, k, -h)
        fp = _evaluate(kin, qp, Tp, layout, robust, others, tg, False)[0]
        fm = _evaluate(kin, qm, Tm, layout, robust, others, tg, False)[0]
        g_fd[k] = (fp - fm) / (2 * h)
    assert np.linalg.norm(g_fd - g) / np.linalg.norm(g) < 1e-5


# ---------------------------------------------------------------------------------------------------------------
# Solving


def test_recovers_reachable_targets(dex: DexH13Model, problem: RetargetProblem) -> None:
    Q, T = smooth_trajectory(dex, 80)
    inputs, fk = reachable_inputs(problem, Q, T, key="reachable")
    params = RetargetParams(smoothness=0.0)
    sol = solve_episode(inputs, params, cache=None)
    assert sol.n_solved == 80 and sol.converged.mean() > 0.95
    out = problem.kin.batch_forward(sol.q, sol.T_world_wrist)
    tip_mm = np.linalg.norm(out["tip_pos"] - fk["tip_pos"], axis=-1) * 1000
    assert tip_mm.mean() <= 1.0 and tip_mm.max() < 5.0
    assert np.abs(sol.q - Q).mean() < 0.03  # joints (observable with tactile pairs on) close
    wrist_mm = np.linalg.norm(sol.T_world_wrist[:, :3, 3] - T[:, :3, 3], axis=-1) * 1000
    assert wrist_mm.mean() < 2.0
    assert sol.losses["tip_position"].shape == (80,) and np.all(sol.losses["total"] >= 0)


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.1, -0.05, 0.2)])
def test_wrist_offset_prior_target_on_reachable_targets(
    dex: DexH13Model, problem: RetargetProblem, rpy: tuple[float, float, float]
) -> None:
    # targets generated with the offset: the robot wrist at T, the glove wrist at T @ T_offset^-1
    # a firm wrist prior: the test is about where the prior's target is
    params = RetargetParams(
        wrist_offset_roll=rpy[0],
        wrist_offset_pitch=rpy[1],
        wrist_offset_yaw=rpy[2],
        wrist_prior_pos=30.0,
        wrist_prior_rot=0.3,
    )
    assert (
        params.has_wrist_offset
        and not RetargetParams(
            wrist_offset_x=0.0,
            wrist_offset_y=0.0,
            wrist_offset_z=0.0,
            wrist_offset_roll=0.0,
            wrist_offset_pitch=0.0,
            wrist_offset_yaw=0.0,
        ).has_wrist_offset
    )
    Q, T = smooth_trajectory(dex, 40, seed=11)
    inputs, fk = reachable_inputs(problem, Q, T, key=f"offset{rpy}", params=params)
    sol = solve_episode(inputs, params, cache=None)
    T_prior = inputs.T_world_wrist @ params.T_wrist_offset("right")
    np.testing.assert_allclose(T_prior, T, atol=1e-12)
    prior_mm = np.linalg.norm(sol.T_world_wrist[:, :3, 3] - T_prior[:, :3, 3], axis=-1) * 1000
    assert prior_mm.max() < 2.0
    # the offset is real: the solved wrist is ~47 mm from the measured (glove) wrist
    meas_mm = np.linalg.norm(sol.T_world_wrist[:, :3, 3] - inputs.T_world_wrist[:, :3, 3], axis=-1) * 1000
    assert np.all(meas_mm > 40.0)
    R_rel = np.einsum("nji,njk->nik", sol.T_world_wrist[:, :3, :3], T_prior[:, :3, :3])
    ang = np.degrees(np.arccos(np.clip((np.trace(R_rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert ang.max() < 1.0
    tip_mm = np.linalg.norm(problem.kin.batch_forward(sol.q, sol.T_world_wrist)["tip_pos"] - fk["tip_pos"], axis=-1)
    assert tip_mm.mean() * 1000 <= 1.0


def test_wrist_offset_matrix_mirrors_left() -> None:
    p = RetargetParams(wrist_offset_roll=0.1, wrist_offset_pitch=-0.05, wrist_offset_yaw=0.2)
    R, L = p.T_wrist_offset("right"), p.T_wrist_offset("left")
    np.testing.assert_allclose(R[:3, 3], [p.wrist_offset_x, p.wrist_offset_y, p.wrist_offset_z])
    M = np.diag([1.0, -1.0, 1.0, 1.0])
    np.testing.assert_allclose(L, M @ R @ M, atol=1e-15)
    np.testing.assert_allclose(R[:3, :3], Rotation.from_euler("ZYX", [0.2, -0.05, 0.1]).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(R[:3, :3] @ R[:3, :3].T, np.eye(3), atol=1e-12)


def test_joint_limits_are_hard(dex: DexH13Model, problem: RetargetProblem) -> None:
    Q, T = smooth_trajectory(dex, 6, seed=5)
    inputs, _ = reachable_inputs(problem, Q, T, key="unreachable", contact=0.0)
    c = T[:, None, :3, 3]
    inputs.tip_pos = c + 2.0 * (inputs.tip_pos - c)  # fingertips twice as far from the wrist: unreachable
    inputs.tip_dir = -inputs.tip_dir  # pointing backwards
    sol = solve_episode(inputs, RetargetParams(wrist_prior_pos=10.0, wrist_prior_rot=10.0), cache=None)
    lo, hi = problem.kin.lower, problem.kin.upper
    assert np.all(sol.q >= lo) and np.all(sol.q <= hi)
    assert np.isclose(sol.q, lo).any() or np.isclose(sol.q, hi).any()


def test_smoothness_reduces_jitter(dex: DexH13Model, problem: RetargetProblem) -> None:
    n = 40
    Q, T = smooth_trajectory(dex, n, seed=6)
    Q[:] = Q[0]  # a still hand ...
    T[:] = T[0]
    inputs, _ = reachable_inputs(problem, Q, T, key="noisy", contact=0.0)
    rng = np.random.default_rng(7)
    inputs.tip_pos = inputs.tip_pos + rng.normal(scale=0.002, size=inputs.tip_pos.shape)  # ... seen with 2 mm noise
    jitter = {}
    for s in (0.0, 1.0):
        sol = solve_episode(inputs, RetargetParams(smoothness=s), cache=None)
        jitter[s] = np.abs(np.diff(sol.q, axis=0)).mean()
    assert jitter[1.0] < 0.5 * jitter[0.0]


def test_hard_coupling_drives_joint3(dex: DexH13Model, problem: RetargetProblem) -> None:
    Q, T = smooth_trajectory(dex, 5, seed=8)
    inputs, _ = reachable_inputs(problem, Q, T, key="coupled")
    sol = solve_episode(inputs, RetargetParams(coupling_mode="hard"), cache=None)
    np.testing.assert_allclose(sol.q[:, [3, 7, 11, 15]], coupled_joint3(sol.q[:, [2, 6, 10, 14]]), atol=1e-12)
    soft = solve_episode(inputs, RetargetParams(coupling_mode="soft", coupling=10.0), cache=None)
    free = solve_episode(inputs, RetargetParams(), cache=None)
    viol = lambda q: np.abs(q[:, [3, 7, 11, 15]] - coupled_joint3(q[:, [2, 6, 10, 14]])).mean()  # noqa: E731
    assert viol(soft.q) < viol(free.q)


def test_solve_frame_warm_start_and_losses(dex: DexH13Model, problem: RetargetProblem) -> None:
    Q, T = smooth_trajectory(dex, 3, seed=9)
    inputs, _ = reachable_inputs(problem, Q, T, key="frames")
    p = RetargetParams()
    s0 = solve_frame(inputs.frame(0), p)
    s1 = solve_frame(inputs.frame(1), p, warm_start=s0)
    assert s1.q.shape == (16,) and s1.T_world_wrist.shape == (4, 4)
    assert set(s1.losses) >= {"tip_position", "tip_direction", "tactile", "wrist_prior", "smoothness", "total"}
    assert s1.iterations <= s0.iterations and s1.losses["smoothness"] > 0.0 and s0.losses["smoothness"] == 0.0


def test_cancellation_stops_promptly(dex: DexH13Model, problem: RetargetProblem) -> None:
    Q, T = smooth_trajectory(dex, 200, seed=10)
    inputs, _ = reachable_inputs(problem, Q, T, key="cancel")
    ev = threading.Event()
    seen = []

    def progress(i: int, n: int) -> None:
        seen.append(i)
        if i >= 10:
            ev.set()

    cache = SolutionCache()
    sol = solve_episode(inputs, RetargetParams(), progress=progress, cancel=ev, cache=cache, progress_every=5)
    assert sol.cancelled and sol.n_solved == 10 and len(cache) == 0
    calls = []
    sol2 = solve_episode(inputs, RetargetParams(), cancel=lambda: calls.append(1) or len(calls) > 3, cache=cache)
    assert sol2.cancelled and sol2.n_solved == 3


def test_cache_hit_on_same_params_hash(dex: DexH13Model, problem: RetargetProblem) -> None:
    Q, T = smooth_trajectory(dex, 12, seed=11)
    inputs, _ = reachable_inputs(problem, Q, T, key="cached")
    cache = SolutionCache(maxsize=2)
    a = solve_episode(inputs, RetargetParams(), cache=cache)
    b = solve_episode(inputs, RetargetParams.from_dict(RetargetParams().to_dict()), cache=cache)
    assert b is a and cache.hits == 1
    c = solve_episode(inputs, RetargetParams(lambda_dir=0.05), cache=cache)
    assert c is not a and c.params_hash != a.params_hash
    solve_episode(inputs, RetargetParams(lambda_dir=0.07), cache=cache)
    assert len(cache) == 2 and cache.get("cached", a.params_hash) is None  # evicted (LRU of 2)


# ---------------------------------------------------------------------------------------------------------------
# Glove side


@pytest.mark.parametrize("side", ["right", "left"])
def test_glove_keypoints_vectorised_match_model(side: str) -> None:
    glove = GloveModel.load(side=side)  # type: ignore[arg-type]
    kp = GloveKeypointModel(glove)
    rng = np.random.default_rng(12)
    n = 5
    lo = np.asarray(glove._model.lowerPositionLimit)[glove._q_idx]
    hi = np.asarray(glove._model.upperPositionLimit)[glove._q_idx]
    Q = rng.uniform(lo, hi, size=(n, len(GLOVE_JOINT_NAMES)))
    T = np.stack([random_pose(rng) for _ in range(n)])
    fr = kp.frames(Q, T)
    assert fr.tip_pos.shape == (n, 4, 3) and fr.taxels.shape == (n, kp.n_taxels, 3)
    for i in range(n):
        T_wb = T[i] @ T_WRIST_BASE
        tax = glove.taxel_positions(Q[i])
        np.testing.assert_allclose(fr.taxels[i], tax @ T_wb[:3, :3].T + T_wb[:3, 3], atol=1e-12)
        pads = glove.frame_poses(Q[i], list(GLOVE_TIP_PADS))
        np.testing.assert_allclose(fr.tip_dir[i], pads[:, :3, 1] @ T_wb[:3, :3].T, atol=1e-12)
    # the tip point is the distal pad's last-row centre: within a taxel pitch of that row's taxels
    for k, pad in enumerate(GLOVE_TIP_PADS):
        uv = glove.taxel_uv(pad)
        last = glove.taxel_poses(pad)[uv[:, 1] == uv[:, 1].max(), :3, 3]
        assert np.linalg.norm(last - kp.tip_local[k], axis=1).min() < 2e-3


def test_episode_inputs_from_arrays_left_hand() -> None:
    problem = RetargetProblem.load("left")
    n = 4
    Q = np.zeros((n, len(GLOVE_JOINT_NAMES)))
    T = np.tile(np.eye(4), (n, 1, 1))
    inputs = EpisodeInputs.from_arrays(problem, Q, T, None, key="left")
    assert inputs.pair_pos.shape == (n, len(problem.glove_flat), 3)
    sol = solve_episode(inputs, RetargetParams(), cache=None)
    assert sol.q.shape == (n, 16) and np.isfinite(sol.losses["total"]).all()


@pytest.mark.parametrize("mode", ["off", "soft", "hard"])
def test_fused_evaluation_matches_terms(kin: HandKinematics, problem: RetargetProblem, mode: str) -> None:
    """The solver's fused per-frame evaluation (palm-frame twist) has the value, gradient and normal equations
    of the terms' generic evaluation (world-aligned twist): f equal, g_palm = V^T g, H_palm = V^T H V with
    V = diag(I, R_palm, R_palm) (1e-12 added to the joint diagonal)."""
    from robopaint_studio.retarget.solver import _Fused, _plan, _solve_core
    from robopaint_studio.retarget.terms import terms_from_params

    rng = np.random.default_rng(13)
    params = RetargetParams(
        coupling_mode=mode, coupling=0.9, wrist_prior_pos=0.5, wrist_prior_rot=0.7, smoothness=0.2,
        lambda_dir=0.3, tactile_weight=2.0,
    )  # fmt: skip
    P = len(problem.dex_flat)
    w = np.where(rng.random(P) < 0.3, rng.uniform(0.1, 1.0, P), 0.0)
    tip_pos, tip_dir = rng.normal(scale=0.2, size=(4, 3)), rng.normal(size=(4, 3))
    pair_pos = rng.normal(scale=0.2, size=(P, 3))
    T_meas, T_prev, q_prev = random_pose(rng), random_pose(rng), rng.uniform(kin.lower, kin.upper)
    q, T = rng.uniform(kin.lower + 0.05, kin.upper - 0.05), random_pose(rng)
    f, H, g = _solve_core(
        _Fused.of(problem), _plan(params, problem), tip_pos, tip_dir, pair_pos, w, T_meas, q, T, q_prev, T_prev,
        1e-2, probe=True,
    )  # fmt: skip
    active = np.flatnonzero(w > 1e-3)
    layout = problem.kin.layout(PointSet.concat(problem.kin.tips, problem.pair_points.take(active)))
    tg = FrameTargets(tip_pos, tip_dir, pair_pos[active], w[active], problem.tactile_norm, T_meas, q_prev, T_prev)
    terms = terms_from_params(params)
    robust = RobustRows(terms, tg, layout.n_points, layout.n_dirs)
    others = [t for t in terms if not isinstance(t, RobustPointTerm)]
    f2, H2, g2, _ = _evaluate(problem.kin, q, T, layout, robust, others, tg, mode == "hard")
    R = (T @ T_WRIST_PALM)[:3, :3]
    V = np.eye(NX)
    V[NQ : NQ + 3, NQ : NQ + 3] = V[NQ + 3 :, NQ + 3 :] = R
    assert f == pytest.approx(f2, rel=1e-12)
    np.testing.assert_allclose(g, V.T @ g2, rtol=1e-10, atol=1e-12 * np.abs(g).max())
    np.testing.assert_allclose(H, V.T @ H2 @ V, rtol=1e-9, atol=1e-10 * np.abs(H).max())


def test_fused_solve_frame_losses_match_terms(dex: DexH13Model, problem: RetargetProblem) -> None:
    """solve_frame's reported losses are the terms' exact values at its solution."""
    Q, T = smooth_trajectory(dex, 3, seed=14)
    inputs, _ = reachable_inputs(problem, Q, T, key="losses")
    p = RetargetParams(coupling_mode="soft", coupling=0.3, smoothness=0.05)
    s0 = solve_frame(inputs.frame(0), p)
    s1 = solve_frame(inputs.frame(1), p, warm_start=s0)
    from robopaint_studio.retarget.solver import pair_weights
    from robopaint_studio.retarget.terms import MIN_PAIR_WEIGHT, terms_from_params

    fi = inputs.frame(1)
    w = pair_weights(fi.pair_force, problem, p)
    active = np.flatnonzero(w > MIN_PAIR_WEIGHT)
    layout = problem.kin.layout(PointSet.concat(problem.kin.tips, problem.pair_points.take(active)))
    st = FrameState(problem.kin, s1.q, s1.T_world_wrist, layout)
    tg = FrameTargets(fi.tip_pos, fi.tip_dir, fi.pair_pos[active], w[active], problem.tactile_norm,
                      fi.T_world_wrist, s0.q, s0.T_world_wrist)  # fmt: skip
    for t in terms_from_params(p):
        assert s1.losses[t.name] == pytest.approx(t.compute(st, tg).value, rel=1e-9, abs=1e-15), t.name
