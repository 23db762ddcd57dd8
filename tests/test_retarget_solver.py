"""The retargeting objective and solver: the compiled objective vs its NumPy reference
(``tests/reference_objective.py``) and both vs finite differences, recovery of reachable targets (made by
DexH13 FK, bypassing the glove), hard joint bounds, smoothing, cancellation, caching, and the glove keypoint
precompute."""

from __future__ import annotations

import dataclasses
import threading
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robopaint_studio.geometry import invert_transform
from robopaint_studio.models import (
    GLOVE_JOINT_NAMES,
    NX,
    T_WRIST_BASE,
    T_WRIST_PALM,
    DexH13Model,
    GloveModel,
    apply_coupling,
    coupled_joint3,
)
from robopaint_studio.models.hand_kinematics import HandKinematics, PointSet
from robopaint_studio.paths import ASSETS_DIR
from robopaint_studio.retarget import (
    EpisodeInputs,
    FrameInputs,
    FrameSolver,
    RetargetParams,
    RetargetProblem,
    SolutionCache,
    pair_weights,
    solve_episode,
    solve_frame,
)
from robopaint_studio.retarget.kernels import MIN_PAIR_WEIGHT, TERM_NAMES
from robopaint_studio.retarget.keypoints import GLOVE_TIP_PADS, GloveKeypointModel
from robopaint_studio.retarget.object_hulls import TABLE, object_hulls

from . import reference_objective as ref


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


def test_hand_kinematics_matches_model_fk(dex: DexH13Model, kin: HandKinematics) -> None:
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


def _fd(fun, q: np.ndarray, T: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central differences of ``fun(q, T)`` (any shape) along the 22 unknowns (palm twist in palm axes)."""
    cols = []
    for k in range(NX):
        dx = np.zeros(NX)
        dx[k] = h
        cols.append((np.asarray(fun(*ref.retract(q, T, dx))) - np.asarray(fun(*ref.retract(q, T, -dx)))) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("hard", [False, True])
def test_point_and_direction_jacobians_match_finite_differences(kin: HandKinematics, hard: bool) -> None:
    rng = np.random.default_rng(2)
    q = rng.uniform(kin.lower + 0.05, kin.upper - 0.05)
    T = random_pose(rng)
    sel = rng.choice(kin.n_taxels, 40, replace=False)
    rows = PointSet.concat(kin.tips, kin.taxels.take(sel), kin.tip_dirs)
    is_point = np.r_[np.ones(44), np.zeros(4)]
    P, J = ref.keypoints(kin, q, T, rows, is_point, hard)
    # the reference's keypoints are the hand's FK (at the coupled joints when hard)
    fk = kin.forward(apply_coupling(q) if hard else q, T)
    np.testing.assert_allclose(P[:4], fk["tip_pos"], atol=1e-12)
    np.testing.assert_allclose(P[4:44], fk["taxels"][sel], atol=1e-12)
    np.testing.assert_allclose(P[44:], fk["tip_dir"], atol=1e-12)
    J_fd = _fd(lambda qq, TT: ref.keypoints(kin, qq, TT, rows, is_point, hard)[0], q, T)
    err = np.linalg.norm(J_fd - J) / np.linalg.norm(J)
    assert err < 1e-6


def _frame(problem: RetargetProblem, rng: np.random.Generator) -> tuple[FrameInputs, np.ndarray]:
    """A random frame (targets anywhere) and pair weights with about a third of the pairs active."""
    P = len(problem.dex_flat)
    fi = FrameInputs(
        problem,
        rng.normal(scale=0.2, size=(4, 3)),
        rng.normal(size=(4, 3)),
        rng.normal(scale=0.2, size=(P, 3)),
        np.zeros(P),
        random_pose(rng),
    )
    return fi, np.where(rng.random(P) < 0.3, rng.uniform(0.1, 1.0, P), 0.0)


def _with_objects(problem: RetargetProblem, fi: FrameInputs, q: np.ndarray, T: np.ndarray) -> FrameInputs:
    """``fi`` measured at the wrist T, with the bundled bottle centred on the hand's collision surface at (q, T)
    (many samples inside it, at many depths) and the table's top through the palm, tilted: both terms act."""
    hulls, _ = object_hulls({"bottle": ASSETS_DIR / "objects" / "bottle.obj"}, table=True)
    assert hulls is not None and hulls.names == (TABLE, "bottle")
    pts = ref.keypoints(problem.kin, q, T, problem.kin.collision_points, np.ones(len(problem.kin.collision_points)),
                        False)[0]  # fmt: skip
    T_world_bottle = np.eye(4)
    T_world_bottle[:3, :3] = Rotation.from_rotvec([0.3, -0.2, 0.1]).as_matrix()
    T_world_bottle[:3, 3] = pts.mean(axis=0) - T_world_bottle[:3, :3] @ hulls.object_spheres[1, :3]
    T_world_table = np.eye(4)
    T_world_table[:3, :3] = Rotation.from_rotvec([0.2, 0.1, 0.0]).as_matrix()
    T_world_table[:3, 3] = T[:3, 3]
    T_ow = invert_transform(np.stack([T_world_table, T_world_bottle]))
    return dataclasses.replace(fi, T_world_wrist=T, hulls=hulls, T_object_world=T_ow)


#: every term on, a wrist offset, a hand scale: the kernel and the reference must agree on all of it
ALL_ON = dict(
    coupling=0.9, wrist_prior_pos=0.5, wrist_prior_rot=0.7, smoothness=0.2, lambda_dir=0.3, tactile_weight=2.0,
    wrist_offset_roll=0.1, wrist_offset_yaw=-0.2, hand_scale=1.05, penetration_weight=50.0, penetration_margin=0.002,
)  # fmt: skip


@pytest.mark.parametrize("name", TERM_NAMES)
def test_term_jacobians_match_finite_differences(problem: RetargetProblem, name: str) -> None:
    rng = np.random.default_rng(3)
    params = RetargetParams(coupling_mode="soft", **ALL_ON)
    fi, w = _frame(problem, rng)
    q_prev, T_prev = rng.uniform(problem.kin.lower, problem.kin.upper), random_pose(rng)
    q, T = rng.uniform(problem.kin.lower + 0.05, problem.kin.upper - 0.05), random_pose(rng)
    fi = _with_objects(problem, fi, q, T)

    def residuals(qq: np.ndarray, TT: np.ndarray) -> list[np.ndarray]:
        return [t.r for t in ref.terms(problem, params, fi, w, qq, TT, q_prev, T_prev)[name]]

    terms = ref.terms(problem, params, fi, w, q, T, q_prev, T_prev)[name]
    assert terms, name
    for k, t in enumerate(terms):
        J_fd = _fd(lambda qq, TT, k=k: residuals(qq, TT)[k], q, T)
        err = np.linalg.norm(J_fd - t.J) / np.linalg.norm(t.J)
        assert err < 1e-5, f"{name}[{k}]: relative Jacobian error {err:.2e}"


@pytest.mark.parametrize("mode", ["off", "soft", "hard"])
def test_kernel_objective_matches_reference(problem: RetargetProblem, mode: str) -> None:
    """The compiled objective (what the solver runs) has the value, gradient, normal equations and term values
    of the NumPy reference, term by term, with every term on."""
    rng = np.random.default_rng(13)
    params = RetargetParams(coupling_mode=mode, **ALL_ON)
    fi, w = _frame(problem, rng)
    q_prev, T_prev = rng.uniform(problem.kin.lower, problem.kin.upper), random_pose(rng)
    q, T = rng.uniform(problem.kin.lower + 0.05, problem.kin.upper - 0.05), random_pose(rng)
    fi = _with_objects(problem, fi, q, T)
    ev = FrameSolver(problem).evaluate(params, fi, q, T, pair_w=w, q_prev=q_prev, T_prev=T_prev)
    f, H, g, values = ref.objective(problem, params, fi, w, q, T, q_prev, T_prev)
    assert ev.f == pytest.approx(f, rel=1e-12)
    np.testing.assert_allclose(ev.g, g, rtol=1e-10, atol=1e-12 * np.abs(g).max())
    np.testing.assert_allclose(ev.H, H, rtol=1e-9, atol=1e-10 * np.abs(H).max())
    for name in TERM_NAMES:
        assert ev.values[name] == pytest.approx(values[name], rel=1e-12, abs=1e-15), name
    assert values["tactile"] > 0 and values["smoothness"] > 0 and (values["coupling"] > 0) == (mode == "soft")
    assert values["penetration"] > 0


@pytest.mark.parametrize("mode", ["off", "soft", "hard"])
def test_kernel_gradient_is_the_objective_gradient(problem: RetargetProblem, mode: str) -> None:
    """The kernel's IRLS gradient g is the gradient of the smoothed objective f it reports (finite differences
    of f along the palm twist and every joint), and its H is symmetric positive semidefinite."""
    rng = np.random.default_rng(4)
    params = RetargetParams(coupling_mode=mode, **ALL_ON)
    fi, w = _frame(problem, rng)
    q_prev, T_prev = rng.uniform(problem.kin.lower, problem.kin.upper), random_pose(rng)
    q, T = rng.uniform(problem.kin.lower + 0.05, problem.kin.upper - 0.05), random_pose(rng)
    fi = _with_objects(problem, fi, q, T)
    solver = FrameSolver(problem)

    def f(qq: np.ndarray, TT: np.ndarray) -> float:
        return solver.evaluate(params, fi, qq, TT, pair_w=w, q_prev=q_prev, T_prev=T_prev).f

    ev = solver.evaluate(params, fi, q, T, pair_w=w, q_prev=q_prev, T_prev=T_prev)
    g_fd = _fd(f, q, T)
    assert np.linalg.norm(g_fd - ev.g) / np.linalg.norm(ev.g) < 1e-5
    np.testing.assert_allclose(ev.H, ev.H.T, atol=0)
    assert np.linalg.eigvalsh(ev.H).min() > -1e-9 * np.abs(ev.H).max()


# ---------------------------------------------------------------------------------------------------------------
# Solving


def test_recovers_reachable_targets(dex: DexH13Model, problem: RetargetProblem) -> None:
    Q, T = smooth_trajectory(dex, 80)
    inputs, fk = reachable_inputs(problem, Q, T, key="reachable")
    params = RetargetParams(smoothness=0.0)
    sol = solve_episode(inputs, params, )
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
    sol = solve_episode(inputs, params, )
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
    sol = solve_episode(inputs, RetargetParams(wrist_prior_pos=10.0, wrist_prior_rot=10.0), )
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
        sol = solve_episode(inputs, RetargetParams(smoothness=s), )
        jitter[s] = np.abs(np.diff(sol.q, axis=0)).mean()
    assert jitter[1.0] < 0.5 * jitter[0.0]


def test_hard_coupling_drives_joint3(dex: DexH13Model, problem: RetargetProblem) -> None:
    Q, T = smooth_trajectory(dex, 5, seed=8)
    inputs, _ = reachable_inputs(problem, Q, T, key="coupled")
    sol = solve_episode(inputs, RetargetParams(coupling_mode="hard"), )
    np.testing.assert_allclose(sol.q[:, [3, 7, 11, 15]], coupled_joint3(sol.q[:, [2, 6, 10, 14]]), atol=1e-12)
    soft = solve_episode(inputs, RetargetParams(coupling_mode="soft", coupling=10.0), )
    free = solve_episode(inputs, RetargetParams(), )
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
    sol = cache.solve_episode(inputs, RetargetParams(), progress=progress, cancel=ev, progress_every=5)
    assert sol.cancelled and sol.n_solved == 10 and len(cache) == 0
    calls = []
    sol2 = cache.solve_episode(inputs, RetargetParams(), cancel=lambda: calls.append(1) or len(calls) > 3)
    assert sol2.cancelled and sol2.n_solved == 3


def test_cache_hit_on_same_params_hash(dex: DexH13Model, problem: RetargetProblem) -> None:
    Q, T = smooth_trajectory(dex, 12, seed=11)
    inputs, _ = reachable_inputs(problem, Q, T, key="cached")
    cache = SolutionCache(maxsize=2)
    a = cache.solve_episode(inputs, RetargetParams())
    b = cache.solve_episode(inputs, RetargetParams.from_dict(RetargetParams().to_dict()))
    assert b is a and cache.hits == 1
    c = cache.solve_episode(inputs, RetargetParams(lambda_dir=0.05))
    assert c is not a and c.params_hash != a.params_hash
    cache.solve_episode(inputs, RetargetParams(lambda_dir=0.07))
    assert len(cache) == 2 and cache.get("cached", a.params_hash) is None  # evicted (LRU of 2)


# ---------------------------------------------------------------------------------------------------------------
# Glove side


@pytest.mark.parametrize("side", ["right", "left"])
def test_glove_keypoints_vectorised_match_model(side: str) -> None:
    glove = GloveModel.load(side=side)  # type: ignore[arg-type]
    kp = GloveKeypointModel(glove)
    rng = np.random.default_rng(12)
    n = 5
    lo, hi = glove.lower, glove.upper  # pinocchio's limits of our joints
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
    sol = solve_episode(inputs, RetargetParams(), )
    assert sol.q.shape == (n, 16) and np.isfinite(sol.losses["total"]).all()


def test_solve_frame_losses_are_the_reference_term_values(dex: DexH13Model, problem: RetargetProblem) -> None:
    """solve_frame's reported losses are the reference's exact term values at its solution."""
    Q, T = smooth_trajectory(dex, 3, seed=14)
    inputs, _ = reachable_inputs(problem, Q, T, key="losses")
    p = RetargetParams(coupling_mode="soft", coupling=0.3, smoothness=0.05)
    solver = FrameSolver(problem)
    s0 = solve_frame(inputs.frame(0), p, solver=solver)
    s1 = solve_frame(inputs.frame(1), p, warm_start=s0, solver=solver)
    fi = inputs.frame(1)
    w = pair_weights(fi.pair_force, problem, p)
    assert (w > MIN_PAIR_WEIGHT).sum() > 0
    _, _, _, values = ref.objective(problem, p, fi, w, s1.q, s1.T_world_wrist, s0.q, s0.T_world_wrist)
    for name in TERM_NAMES:
        assert s1.losses[name] == pytest.approx(values[name], rel=1e-9, abs=1e-15), name
    assert s1.losses["total"] == pytest.approx(sum(values.values()), rel=1e-9)
