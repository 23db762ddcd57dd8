"""Arm IK with mink: reaching FK targets, flagging unreachable ones, smooth warm-started solutions."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robopaint_studio.geometry import make_transform
from robopaint_studio.render.arm_ik import ArmIKParams, solve_arm_ik, solve_arm_ik_frame
from robopaint_studio.render.robot import WRIST_SITE, RobotScene

T_BW = make_transform(Rotation.from_euler("z", 0.6).as_matrix(), [0.2, -0.4, -0.7])


@pytest.fixture(scope="module")
def scene() -> RobotScene:
    return RobotScene.build(T_robotbase_world=T_BW)


def smooth_arm_trajectory(scene: RobotScene, n: int, seed: int = 0, fps: float = 30.0) -> np.ndarray:
    """(n, n_arm) sum-of-sines joint trajectory around the home posture (rad)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None] / fps
    amp, freq, phase = (rng.uniform(0.2, 0.5, scene.n_arm), rng.uniform(0.05, 0.2, scene.n_arm),
                        rng.uniform(0, 2 * np.pi, scene.n_arm))  # fmt: skip
    return scene.home() + amp * np.sin(2 * np.pi * freq * t + phase)


def wrist_fk(scene: RobotScene, Q: np.ndarray) -> np.ndarray:
    """(n, 4, 4) T_world_wrist of the wrist site at each arm posture (the IK model's FK)."""
    m = scene.ik_model
    d = mujoco.MjData(m)
    sid = m.site(WRIST_SITE).id
    out = np.tile(np.eye(4), (len(Q), 1, 1))
    for i, q in enumerate(Q):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        out[i, :3, :3] = d.site_xmat[sid].reshape(3, 3)
        out[i, :3, 3] = d.site_xpos[sid]
    return out


def test_reaches_fk_targets(scene: RobotScene) -> None:
    Q = smooth_arm_trajectory(scene, 150)
    T = wrist_fk(scene, Q)
    traj = solve_arm_ik(scene, T)
    assert traj.q.shape == (150, 6) and traj.reachable.all() and traj.unreachable_frames.size == 0
    assert traj.pos_err_m.max() < 1e-3 and traj.rot_err_rad.max() < np.radians(0.1)
    # the solutions are consistent: their FK reproduces the targets
    assert np.allclose(wrist_fk(scene, traj.q)[:, :3, 3], T[:, :3, 3], atol=1e-3)
    # warm-started and smooth: consecutive solutions stay close (the generating trajectory moves <= ~0.02 rad)
    assert np.abs(np.diff(traj.q, axis=0)).max() < 0.05
    # the hand joints were not touched (the scene's state is separate)
    assert scene.ik_model.nq == scene.n_arm


def test_scene_wrist_follows_ik(scene: RobotScene) -> None:
    T = wrist_fk(scene, smooth_arm_trajectory(scene, 5, seed=2))
    traj = solve_arm_ik(scene, T)
    scene.set_state(q_arm=traj.q[-1], q_hand=np.zeros(16))
    assert np.allclose(scene.T_world_site(WRIST_SITE)[:3, 3], T[-1, :3, 3], atol=1e-3)


def test_unreachable_flagged(scene: RobotScene) -> None:
    Q = smooth_arm_trajectory(scene, 40, seed=1)
    T = wrist_fk(scene, Q)
    T[20:25, :3, 3] += [2.0, 0.0, 0.0]  # 2 m away: beyond the UR5's ~0.85 m reach
    T[30, 0, 0] = np.nan
    traj = solve_arm_ik(scene, T)
    assert list(traj.unreachable_frames[:5]) == [20, 21, 22, 23, 24] and not traj.reachable[30]
    assert traj.pos_err_m[20:25].min() > 0.5
    assert traj.reachable[:20].all() and traj.reachable[36:].all()  # recovers once the target is back in reach
    assert np.isfinite(traj.q).all()


def test_single_frame(scene: RobotScene) -> None:
    q_true = scene.home() + np.array([0.3, -0.2, 0.25, 0.1, -0.3, 0.4])
    T = wrist_fk(scene, q_true[None])[0]
    q, dp, dr, ok = solve_arm_ik_frame(scene, T)
    assert ok and dp < 1e-3 and dr < np.radians(0.1) and q.shape == (6,)
    far = T.copy()
    far[:3, 3] += [0.0, 0.0, 2.0]
    assert not solve_arm_ik_frame(scene, far)[3]


def test_tolerances_configurable(scene: RobotScene) -> None:
    T = wrist_fk(scene, smooth_arm_trajectory(scene, 3, seed=4))
    T[:, :3, 3] += [0.0, 0.0, 2.0]
    loose = solve_arm_ik(scene, T, params=ArmIKParams(pos_tol_m=10.0, rot_tol_rad=np.pi))
    assert loose.reachable.all()
