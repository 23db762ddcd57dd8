"""Arm IK with mink: per frame, bring the scene's wrist site to a target ``T_world_wrist`` (4x4, DF-2 world).

The MuJoCo world is the DF-2 world with the arm's base at ``inv(T_robotbase_world)`` (see :mod:`.robot`), so a
world target is the base-frame target ``T_robotbase_world @ T_world_wrist``. The IK runs on the scene's
``ik_model`` (the arm alone, same base and wrist site): the hand joints are not variables (they come from
retargeting).

Per frame: a ``FrameTask`` on the wrist site, a ``PostureTask`` toward the previous frame's solution (smoothness;
it also settles a redundant arm's null space), ``ConfigurationLimit`` (joint range) and ``VelocityLimit`` (URDF
joint speeds over one frame period ``1 / fps``), warm-started from frame t-1, up to ``iters_per_frame`` steps of
``mink.solve_ik`` (QP solver ``daqp``, which mink installs). The first frame (and :func:`solve_arm_ik_frame`)
has no velocity limit and more steps, to converge from the start posture.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mink
import numpy as np
from numpy.typing import NDArray

from robopaint_studio.errors import RobopaintError
from robopaint_studio.render.robot import WRIST_SITE, RobotScene

__all__ = ["ArmIK", "ArmIKCancelled", "ArmIKParams", "ArmTrajectory", "solve_arm_ik", "solve_arm_ik_frame"]


@dataclass(frozen=True)
class ArmIKParams:
    """IK settings: tolerances for ``reachable`` (m, rad), task costs, solver steps and frame rate (Hz)."""

    pos_tol_m: float = 5e-3
    rot_tol_rad: float = float(np.radians(3.0))
    position_cost: float = 1.0
    orientation_cost: float = 0.5
    posture_cost: float = 1e-3
    damping: float = 1e-6
    iters_per_frame: int = 4
    iters_first_frame: int = 100
    #: Stop a frame's steps once the wrist is this close (m, rad).
    converged_pos_m: float = 1e-5
    converged_rot_rad: float = 1e-4
    fps: float = 30.0
    velocity_limits: bool = True
    solver: str = "daqp"
    #: extra starts tried for the first frame besides ``q0`` (deterministic, around the home posture)
    n_seeds: int = 6


@dataclass
class ArmTrajectory:
    """IK result: ``q`` (n, n_arm) rad in ``scene.arm_joint_names`` order; ``pos_err_m`` (n,) and ``rot_err_rad``
    (n,) wrist-site error; ``reachable`` (n,) both within the tolerances."""

    q: NDArray
    pos_err_m: NDArray
    rot_err_rad: NDArray
    reachable: NDArray

    @property
    def unreachable_frames(self) -> NDArray:
        """Indices of frames whose target was not reached."""
        return np.flatnonzero(~self.reachable)


class ArmIK:
    """A reusable mink IK problem on ``scene.ik_model``: :meth:`step` solves one frame from the current
    configuration."""

    def __init__(self, scene: RobotScene, params: ArmIKParams = ArmIKParams()) -> None:
        self.scene, self.params = scene, params
        m = scene.ik_model
        self.configuration = mink.Configuration(m)
        self.frame_task = mink.FrameTask(
            WRIST_SITE, "site", position_cost=params.position_cost, orientation_cost=params.orientation_cost
        )
        self.posture_task = mink.PostureTask(m, cost=params.posture_cost)
        self.limits: list[mink.Limit] = [mink.ConfigurationLimit(m)]
        self.velocity_limit = (
            mink.VelocityLimit(m, scene.arm_velocity_limits)
            if params.velocity_limits and scene.arm_velocity_limits
            else None
        )
        self._site = m.site(WRIST_SITE).id

    def error(self, T_world_wrist: NDArray) -> tuple[float, float]:
        """Position (m) and rotation (rad) error of the wrist site to a target at the current configuration."""
        d = self.configuration.data
        dp = float(np.linalg.norm(d.site_xpos[self._site] - T_world_wrist[:3, 3]))
        R = d.site_xmat[self._site].reshape(3, 3).T @ T_world_wrist[:3, :3]
        return dp, float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))

    def step(self, T_world_wrist: NDArray, q_init: NDArray, *, first: bool = False) -> tuple[NDArray, float, float]:
        """Solve one frame from ``q_init`` (n_arm,): returns q (n_arm,) rad, position (m) and rotation (rad)
        error. ``first``: no velocity limit and ``iters_first_frame`` steps."""
        p = self.params
        T = np.asarray(T_world_wrist, dtype=np.float64)
        cfg = self.configuration
        cfg.update(np.asarray(q_init, dtype=np.float64))
        self.frame_task.set_target(mink.SE3.from_matrix(T))
        self.posture_task.set_target(cfg.q.copy())
        tasks = [self.frame_task, self.posture_task]
        iters = p.iters_first_frame if first else p.iters_per_frame
        limits = self.limits if (first or self.velocity_limit is None) else [*self.limits, self.velocity_limit]
        dt = 1.0 / (p.fps * iters)  # velocity limits bound the motion over one frame period
        err = self.error(T)
        for _ in range(iters):
            if err[0] < p.converged_pos_m and err[1] < p.converged_rot_rad:
                break
            v = mink.solve_ik(cfg, tasks, dt, p.solver, damping=p.damping, limits=limits)
            cfg.integrate_inplace(v, dt)
            err = self.error(T)
        return cfg.q.copy(), err[0], err[1]


def solve_arm_ik_frame(
    scene: RobotScene, T_world_wrist: NDArray, *, q_init: NDArray | None = None, params: ArmIKParams = ArmIKParams()
) -> tuple[NDArray, float, float, bool]:
    """One frame (for the GUI): ``T_world_wrist`` (4, 4) -> q (n_arm,) rad, position error (m), rotation error
    (rad), reachable. Starts from ``q_init`` (default ``scene.home()``) without velocity limits."""
    ik = ArmIK(scene, params)
    q, dp, dr = ik.step(T_world_wrist, scene.home() if q_init is None else q_init, first=True)
    return q, dp, dr, bool(dp <= params.pos_tol_m and dr <= params.rot_tol_rad)


def _seeds(scene: RobotScene, home: NDArray, n: int) -> list[NDArray]:
    """``n`` deterministic starts around ``home`` (uniform in +-90 deg per joint, clipped to the limits)."""
    rng = np.random.default_rng(0)
    lo, hi = scene.ik_model.jnt_range[:, 0], scene.ik_model.jnt_range[:, 1]
    return [np.clip(home + rng.uniform(-np.pi / 2, np.pi / 2, len(home)), lo, hi) for _ in range(n)]


def _best_of(ik: ArmIK, T: NDArray, starts: list[NDArray], params: ArmIKParams) -> tuple[NDArray, float, float]:
    """The lowest-error solution of a first-frame solve from each start (stops at the first that converges)."""
    best: tuple[NDArray, float, float] | None = None
    for start in starts:
        q, dp, dr = ik.step(T, start, first=True)
        if best is None or dp + 0.1 * dr < best[1] + 0.1 * best[2]:
            best = (q, dp, dr)
        if dp <= params.pos_tol_m and dr <= params.rot_tol_rad:
            break
    assert best is not None
    return best


class ArmIKCancelled(RobopaintError):
    """``should_stop`` answered True: the trajectory was left unfinished (its parameters are stale)."""


def solve_arm_ik(
    scene: RobotScene,
    T_world_wrist: NDArray,
    *,
    q0: NDArray | None = None,
    params: ArmIKParams = ArmIKParams(),
    should_stop: Callable[[], bool] | None = None,
) -> ArmTrajectory:
    """A trajectory: ``T_world_wrist`` (n, 4, 4) DF-2 world -> :class:`ArmTrajectory`. Frame 0 starts from ``q0``
    (default ``scene.home()``); frame t warm-starts from frame t-1. Non-finite targets keep the previous q and
    are unreachable. ``should_stop`` is asked every few frames; True raises :class:`ArmIKCancelled`."""
    T_all = np.asarray(T_world_wrist, dtype=np.float64).reshape(-1, 4, 4)
    n = len(T_all)
    ik = ArmIK(scene, params)
    q = np.zeros((n, scene.n_arm))
    pos_err, rot_err = np.full(n, np.inf), np.full(n, np.inf)
    home = scene.home()
    q_prev = home if q0 is None else np.asarray(q0, dtype=np.float64)
    first, lost = True, False
    for t in range(n):
        if should_stop is not None and t % 8 == 0 and should_stop():
            raise ArmIKCancelled(f"arm IK stopped at frame {t} of {n}")
        if not np.isfinite(T_all[t]).all():
            q[t] = q_prev
            continue
        if first:  # no previous solution: the best of several starts (IK from one start can stall at a limit)
            starts = [q_prev, *_seeds(scene, home, params.n_seeds)]
            q[t], pos_err[t], rot_err[t] = _best_of(ik, T_all[t], starts, params)
        elif lost:  # the last frame was out of reach: re-acquire without the velocity limit, also from home
            q[t], pos_err[t], rot_err[t] = _best_of(ik, T_all[t], [q_prev, home], params)
        else:
            q[t], pos_err[t], rot_err[t] = ik.step(T_all[t], q_prev, first=False)
        q_prev, first = q[t], False
        lost = not (pos_err[t] <= params.pos_tol_m and rot_err[t] <= params.rot_tol_rad)
    reachable = (pos_err <= params.pos_tol_m) & (rot_err <= params.rot_tol_rad)
    return ArmTrajectory(q=q, pos_err_m=pos_err, rot_err_rad=rot_err, reachable=reachable)
