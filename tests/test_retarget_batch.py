"""The batched episode solver (:mod:`robopaint_studio.retarget.batch`): vectorised FK and evaluation against
pinocchio and the per-frame solver, the same solution as the sequential solver when both converge (reachable
and noisy targets), hard bounds, hard coupling, exact losses, cancellation and progress."""

from __future__ import annotations

import threading
from types import SimpleNamespace

import numpy as np
import pytest

import robopaint_studio.retarget.solver as solver_mod
from robopaint_studio.models.dexh13 import T_WRIST_PALM, DexH13Model, coupled_joint3
from robopaint_studio.retarget.batch import BatchKinematics, _Batch, solve_episode_batched
from robopaint_studio.retarget.frame_state import FrameState, PointSet
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.solver import (
    EpisodeInputs,
    RetargetProblem,
    _Fused,
    _plan,
    _solve_core,
    pair_weights,
    solve_episode,
)
from robopaint_studio.retarget.terms import MIN_PAIR_WEIGHT, FrameTargets, terms_from_params

_OFFSETS = (
    "wrist_offset_x",
    "wrist_offset_y",
    "wrist_offset_z",
    "wrist_offset_roll",
    "wrist_offset_pitch",
    "wrist_offset_yaw",
)


def params(**kw) -> RetargetParams:
    """Parameters with no glove -> robot wrist offset (where the params have one): the synthetic targets below
    are made at the measured wrist, so that the wrist prior agrees with them. A firm wrist prior makes the
    problem well posed (the default vendor-weak prior leaves a near-flat wrist/finger trade-off, where two
    solvers may stop at different points of the same valley)."""
    zero = {k: 0.0 for k in _OFFSETS if k in RetargetParams.field_names()}
    # pinned rather than the defaults (which are tuned for real data): the comparison needs a fixed problem
    base = {"wrist_prior_pos": 30.0, "wrist_prior_rot": 0.3, "tactile_weight": 5.0}
    return RetargetParams(**{**base, **zero, **kw})


@pytest.fixture(scope="module")
def dex() -> DexH13Model:
    return DexH13Model.load(side="right")


@pytest.fixture(scope="module")
def problem(dex: DexH13Model) -> RetargetProblem:
    sel = np.arange(0, 1140, 3)
    return RetargetProblem(dex, SimpleNamespace(glove_flat=sel, dex_flat=sel, weight=np.ones(len(sel))))


def trajectory(dex: DexH13Model, n: int, seed: int = 0, fps: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """Smooth (0.2-0.6 Hz) joints inside the limits and a moving wrist, as in the benchmark."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    t = (np.arange(n) / fps)[:, None]
    ph, fr = rng.uniform(0, 2 * np.pi, 16), rng.uniform(0.2, 0.6, 16)
    Q = dex.lower + (dex.upper - dex.lower) * (0.5 + 0.4 * np.sin(2 * np.pi * fr * t + ph))
    T = np.tile(np.eye(4), (n, 1, 1))
    w = 2 * np.pi * 0.2 * t
    T[:, :3, 3] = np.concatenate([0.3 + 0.05 * np.sin(w), 0.1 * np.cos(w), 0.2 + 0.02 * np.sin(2 * w)], 1)
    T[:, :3, :3] = Rotation.from_rotvec(np.concatenate([0.3 * np.sin(w), 0.2 * np.cos(w), 0.1 + 0 * t], 1)).as_matrix()
    return Q, T


def make_inputs(problem: RetargetProblem, Q, T, *, key: str, noise: float = 0.0, seed: int = 0) -> EpisodeInputs:
    fk = problem.kin.batch_forward(Q, T)
    P = len(problem.dex_flat)
    force = np.zeros((len(Q), P))
    force[:, : P // 3] = 1.0
    rng = np.random.default_rng(seed)
    tips = fk["tip_pos"] + rng.normal(scale=noise, size=fk["tip_pos"].shape)
    return EpisodeInputs(problem, key, tips, fk["tip_dir"], fk["taxels"][:, problem.dex_flat], force, T)


def test_batch_kinematics_match_pinocchio(dex: DexH13Model, problem: RetargetProblem) -> None:
    bk = BatchKinematics.of(_Fused.of(problem))
    assert bk.vectorised
    Q = np.random.default_rng(1).uniform(dex.lower, dex.upper, (20, 16))
    Hb, J6 = bk(Q)
    Hb2, J62 = bk._loop(Q)
    np.testing.assert_allclose(Hb, Hb2, atol=1e-12)
    np.testing.assert_allclose(J6, J62, atol=1e-12)


@pytest.mark.parametrize("mode", ["soft", "hard"])
def test_batched_evaluation_matches_solver_core(dex: DexH13Model, problem: RetargetProblem, mode: str) -> None:
    """The batched objective and normal equations are the per-frame solver's, frame by frame."""
    n = 6
    Q, T = trajectory(dex, n, seed=2)
    inputs = make_inputs(problem, Q, T, key="eval")
    p = RetargetParams(coupling_mode=mode, coupling=0.5, smoothness=0.2, lambda_dir=0.3)
    bt = _Batch(inputs, p)
    rng = np.random.default_rng(3)
    q = np.clip(Q + rng.normal(scale=0.05, size=Q.shape), dex.lower, dex.upper)
    Tw = T.copy()
    Tw[:, :3, 3] += rng.normal(scale=0.003, size=(n, 3))
    q_prev = np.concatenate([Q[:1], Q[:-1]])
    T_prev = np.concatenate([T[:1], T[:-1]])
    sm = np.full(n, p.smoothness)
    sm[0] = 0.0
    st = bt.objective(np.arange(n), q, Tw @ T_WRIST_PALM, (q_prev, T_prev @ T_WRIST_PALM, sm))
    H, g = bt.normal_equations(st)
    W = pair_weights(inputs.pair_force, problem, p)
    for i in range(n):
        f1, H1, g1, *_ = _solve_core(
            _Fused.of(problem), _plan(p, problem), inputs.tip_pos[i], inputs.tip_dir[i], inputs.pair_pos[i], W[i],
            T[i], q[i], Tw[i], q_prev[i] if i else None, T_prev[i] if i else None, 1e-2, probe=True,
        )  # fmt: skip
        assert st["f"][i] == pytest.approx(f1, rel=1e-12)
        np.testing.assert_allclose(H[i], H1, rtol=1e-9, atol=1e-10 * np.abs(H1).max())
        np.testing.assert_allclose(g[i], g1, rtol=1e-9, atol=1e-10 * np.abs(g1).max())


@pytest.fixture()
def tight(monkeypatch: pytest.MonkeyPatch) -> dict:
    """Both solvers run to convergence (the sequential solver's default stop, a 1 % relative decrease, leaves
    a path-dependent slack that no other method reproduces): the tolerances the batched solver gets."""
    monkeypatch.setattr(solver_mod, "REL_TOL", 1e-8)
    monkeypatch.setattr(solver_mod, "ABS_TOL", 1e-14)
    return {"rel_tol": 1e-8, "abs_tol": 1e-14, "sweep_tol": 1e-8, "max_sweeps": 100, "sweep_iterations": 50}


@pytest.mark.parametrize("noise", [0.0, 0.002], ids=["reachable", "noisy"])
def test_batched_matches_sequential(dex: DexH13Model, problem: RetargetProblem, tight: dict, noise: float) -> None:
    """The GUI's re-solve: warm from the solution of other parameters, the batched solver lands on the
    sequential solver's solution (<= 0.1 mm fingertips, <= 1e-3 rad joints) with the same per-frame losses."""
    n = 20
    Q, T = trajectory(dex, n, seed=4)
    inputs = make_inputs(problem, Q, T, key=f"match{noise}", noise=noise)
    old = solve_episode(inputs, params(coupling_mode="soft", coupling=0.01), cache=None)
    new = params(coupling_mode="soft", coupling=0.01, lambda_dir=0.02, smoothness=0.02, tolerance=1e-9, iterations=300)
    seq = solve_episode(inputs, new, cache=None)
    bat = solve_episode_batched(inputs, new, warm=old, **tight)
    assert seq.converged.all()
    assert bat.n_solved == n and not bat.cancelled and bat.converged.all()
    assert bat.params_hash == seq.params_hash and bat.key == seq.key
    a = problem.kin.batch_forward(seq.q, seq.T_world_wrist)
    b = problem.kin.batch_forward(bat.q, bat.T_world_wrist)
    assert np.linalg.norm(a["tip_pos"] - b["tip_pos"], axis=-1).max() <= 1e-4
    # joints: 1e-3 rad on exact targets; with 2 mm noise a weakly observed joint drifts along the chain by the
    # two solvers' stopping slack (~7e-5 rad per frame here, growing with t), so 2e-3 over these 20 frames
    assert np.abs(seq.q - bat.q).max() <= (1e-3 if noise == 0.0 else 2e-3)
    assert set(bat.losses) == set(seq.losses)
    rtol, atol = (1e-3, 1e-6) if noise == 0.0 else (1e-2, 2e-5)  # the same slack as the joints'
    for k in seq.losses:
        np.testing.assert_allclose(bat.losses[k], seq.losses[k], rtol=rtol, atol=atol, err_msg=k)


def test_batched_cold_start_and_default_tolerance(dex: DexH13Model, problem: RetargetProblem) -> None:
    """Without ``warm`` (a sequential pass, then sweeps) and with the default tolerances: a converged solution
    on the reachable targets, no worse than the sequential one."""
    n = 20
    Q, T = trajectory(dex, n, seed=5)
    inputs = make_inputs(problem, Q, T, key="cold")
    p = params()
    seq = solve_episode(inputs, p, cache=None)
    bat = solve_episode_batched(inputs, p)
    assert bat.converged.all() and bat.iterations.min() >= 1
    assert bat.losses["total"].sum() <= seq.losses["total"].sum() + 1e-9
    out = problem.kin.batch_forward(bat.q, bat.T_world_wrist)
    assert (np.linalg.norm(out["tip_pos"] - problem.kin.batch_forward(Q, T)["tip_pos"], axis=-1) * 1e3).mean() < 1.0


def test_batched_losses_are_the_terms_values(dex: DexH13Model, problem: RetargetProblem) -> None:
    n = 8
    Q, T = trajectory(dex, n, seed=6)
    inputs = make_inputs(problem, Q, T, key="losses", noise=0.001)
    p = params(coupling_mode="soft", coupling=0.3, smoothness=0.05)
    sol = solve_episode_batched(inputs, p, warm=solve_episode(inputs, params(), cache=None))
    W = pair_weights(inputs.pair_force, problem, p)
    for i in (0, 3, n - 1):
        fi = inputs.frame(i)
        active = np.flatnonzero(W[i] > MIN_PAIR_WEIGHT)
        layout = problem.kin.layout(PointSet.concat(problem.kin.tips, problem.pair_points.take(active)))
        st = FrameState(problem.kin, sol.q[i], sol.T_world_wrist[i], layout)
        prev = (sol.q[i - 1], sol.T_world_wrist[i - 1]) if i else (None, None)
        tg = FrameTargets(fi.tip_pos, fi.tip_dir, fi.pair_pos[active], W[i][active], problem.tactile_norm,
                          fi.T_world_wrist, *prev)  # fmt: skip
        total = 0.0
        for t in terms_from_params(p):
            res = t.compute(st, tg)
            v = 0.0 if res is None else res.value
            assert sol.losses[t.name][i] == pytest.approx(v, rel=1e-9, abs=1e-15), (i, t.name)
            total += v
        assert sol.losses["total"][i] == pytest.approx(total, rel=1e-12)


def test_batched_joint_limits_and_hard_coupling(dex: DexH13Model, problem: RetargetProblem) -> None:
    n = 6
    Q, T = trajectory(dex, n, seed=7)
    inputs = make_inputs(problem, Q, T, key="limits")
    inputs.pair_force[:] = 0.0
    c = T[:, None, :3, 3]
    inputs.tip_pos = c + 2.0 * (inputs.tip_pos - c)  # unreachable: fingertips twice as far from the wrist
    inputs.tip_dir = -inputs.tip_dir
    warm = solve_episode(inputs, params(), cache=None)
    sol = solve_episode_batched(inputs, params(wrist_prior_pos=10.0, wrist_prior_rot=10.0), warm=warm)
    lo, hi = problem.kin.lower, problem.kin.upper
    assert np.all(sol.q >= lo) and np.all(sol.q <= hi)
    assert np.isclose(sol.q, lo).any() or np.isclose(sol.q, hi).any()
    hard = solve_episode_batched(make_inputs(problem, Q, T, key="hard"), params(coupling_mode="hard"), warm=warm)
    np.testing.assert_allclose(hard.q[:, [3, 7, 11, 15]], coupled_joint3(hard.q[:, [2, 6, 10, 14]]), atol=1e-12)
    assert np.all(hard.q >= lo) and np.all(hard.q <= hi)


def test_batched_cancel_and_progress(dex: DexH13Model, problem: RetargetProblem) -> None:
    n = 25
    Q, T = trajectory(dex, n, seed=8)
    inputs = make_inputs(problem, Q, T, key="cancel")
    warm = solve_episode(inputs, params(), cache=None)
    seen: list[tuple[int, int]] = []
    sol = solve_episode_batched(inputs, params(smoothness=0.05), warm=warm, progress=lambda i, m: seen.append((i, m)))
    assert seen[-1] == (n, n) and all(m == n for _, m in seen) and not sol.cancelled
    # cancelled before anything is final: nothing solved, unsolved frames as the sequential solver leaves them
    sol0 = solve_episode_batched(inputs, params(smoothness=0.05), warm=warm, cancel=lambda: True)
    assert sol0.cancelled and sol0.n_solved == 0 and np.isnan(sol0.losses["total"]).all()
    # cancelled after the first sweep: the final prefix is returned
    ev = threading.Event()
    sol1 = solve_episode_batched(inputs, params(smoothness=0.05), warm=warm, cancel=ev, progress=lambda i, m: ev.set())
    assert sol1.cancelled and 0 <= sol1.n_solved < n
    assert np.isnan(sol1.losses["total"][sol1.n_solved :]).all()
    assert np.isfinite(sol1.losses["total"][: sol1.n_solved]).all()
    np.testing.assert_allclose(sol1.q[: sol1.n_solved], sol.q[: sol1.n_solved], atol=1e-9)
