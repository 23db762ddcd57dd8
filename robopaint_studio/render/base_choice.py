"""A robot base chosen from the views being rendered: where the arm reaches the demonstration and hides the
least of the hand and the objects in those views.

    T_world_robotbase = choose_robot_base(episode, "right", T_world_table, views, hand=solution["right"])

Candidates stand on the table plane on rings around the measured wrists' mean position (``radii_m``,
``n_angles`` directions), z up, x pointing at the wrists, plus the default placement
(:func:`~robopaint_studio.render.placement.episode_robot_base`); those within ``object_clearance_m`` of an
object or ``camera_clearance_m`` of a camera are dropped. Each is scored in two stages:

1. screening, on a copy of one robot scene with only the base moved: arm IK (no velocity limit, more steps
   per frame) on ``n_reach_frames`` frames spread over the episode, occlusion
   (:mod:`~robopaint_studio.render.occlusion`) at ``n_score_frames`` of them;
2. the ``verify`` best are re-scored on the replay itself: the scene built at that base and the arm solved over
   every frame as :class:`~robopaint_studio.render.playback.RobotPlayback` does. The arm IK is branchy (a
   slightly different target sequence can settle the elbow on the other side), so only this stage says what
   the painted frames will show; the choice is the best verified candidate.

cost = mean hidden fraction (hand and objects, over views and scored frames)
       + ``reach_weight`` x (1 - reachable fraction) + ``across_weight`` x (1 - across) / 2,
where across in [-1, 1] is how squarely the base stands across the wrists from the cameras: with nothing
else to choose between (no occlusion anywhere), the arm goes behind the scene as the cameras see it.
Candidates reaching fewer than ``min_reachable`` of the screened frames are not rendered.

Cost on the bundled sample (150 frames, one view, 25 candidates): about 4 s on a CPU GL
(``benchmarks/bench_occlusion.py``), of which the screening is fixed (it sees ``n_reach_frames`` frames
whatever the length) and the verification grows with the episode (the full arm IK, about 4 ms per frame,
``verify`` times: some 7 s more for a 30 s episode).
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from ..episode.reader import Episode
from ..geometry import invert_transform, make_transform
from .arm_ik import ArmIKParams, solve_arm_ik
from .occlusion import OcclusionMeter, OcclusionReport, ViewsArg, named_views
from .placement import episode_robot_base
from .playback import HandReplay, RobotPlayback, build_robot_scene
from .robot import RobotScene

if TYPE_CHECKING:
    from ..overlay.overlay_models import OverlayModels

__all__ = [
    "BaseCandidate",
    "BaseChoiceParams",
    "candidate_bases",
    "choose_robot_base",
    "rank_robot_bases",
    "workspace_centre",
]


@dataclass(frozen=True)
class BaseChoiceParams:
    """Candidates (rings of ``n_angles`` directions at ``radii_m`` metres from the wrists' mean, on the table),
    frames screened for reach / scored for occlusion, render width (px) and the cost's weights."""

    radii_m: tuple[float, ...] = (0.5, 0.65)
    n_angles: int = 12
    object_clearance_m: float = 0.2
    camera_clearance_m: float = 0.4
    n_reach_frames: int = 16
    n_score_frames: int = 8
    max_width: int = 160
    verify: int = 2
    min_reachable: float = 0.8
    reach_weight: float = 2.0
    across_weight: float = 0.02
    #: IK of the screening: frames far apart (no velocity limit, more steps to get from one to the next), fewer
    #: starts and steps for the first frame (the verification solves it as the replay does)
    screen_ik: ArmIKParams = ArmIKParams(velocity_limits=False, iters_per_frame=20, iters_first_frame=40, n_seeds=3)


@dataclass(frozen=True)
class BaseCandidate:
    """One scored base. ``hidden``: mean hidden fraction of hand and objects (NaN: not rendered, too little
    reach); ``reachable``: fraction of frames the arm reaches (screened frames, or every frame once
    ``verified``); ``across`` in [-1, 1]; ``report``: occlusion at the scored frames (None: not rendered);
    ``playback``: the replay it was verified on (None unless ``verified``)."""

    T_world_robotbase: np.ndarray
    cost: float
    hidden: float
    reachable: float
    across: float
    verified: bool
    report: OcclusionReport | None = None
    playback: RobotPlayback | None = dataclasses.field(default=None, repr=False)


@dataclass(frozen=True)
class _Hand:
    """A hand replay target: DexH13 joints ``q`` (n, 16) rad and robot wrist ``T_world_wrist`` (n, 4, 4)."""

    q: np.ndarray
    T_world_wrist: np.ndarray


def _measured_hand(episode: Episode, side: str) -> _Hand:
    """Without a retargeting: the glove wrists moved by the default glove -> robot wrist offset, the hand open."""
    from ..retarget.params import RetargetParams  # retargeting is only needed for this fallback

    T = episode.hands[side].T_world_wrist() @ RetargetParams().T_wrist_offset(side)
    return _Hand(np.zeros((len(T), 16)), T)


def workspace_centre(T_world_table: np.ndarray, wrist_positions: np.ndarray) -> np.ndarray:
    """(3,) the wrists' mean position (NaN rows ignored; none: the table origin) dropped onto the table plane."""
    w = np.asarray(wrist_positions, dtype=np.float64).reshape(-1, 3)
    w = w[np.isfinite(w).all(axis=1)]
    origin, z = T_world_table[:3, 3], T_world_table[:3, 2]
    centre = w.mean(axis=0) if len(w) else origin
    return centre - np.dot(centre - origin, z) * z


def candidate_bases(
    T_world_table: np.ndarray, wrist_positions: np.ndarray, *, radii_m: tuple[float, ...], n_angles: int
) -> tuple[np.ndarray, np.ndarray]:
    """``T_world_robotbase`` (k, 4, 4) on the table plane around :func:`workspace_centre`, z = the table normal,
    x pointing at that centre, and (k, 3) the unit directions from the centre to each base. The first
    direction is the table's -x (the default placement's side)."""
    centre = workspace_centre(T_world_table, wrist_positions)
    x_t, y_t, z = T_world_table[:3, 0], T_world_table[:3, 1], T_world_table[:3, 2]
    poses, dirs = [], []
    for r in radii_m:
        for k in range(n_angles):
            theta = np.pi + 2 * np.pi * k / n_angles
            u = np.cos(theta) * x_t + np.sin(theta) * y_t
            x = -u
            poses.append(make_transform(np.stack([x, np.cross(z, x), z], axis=1), centre + r * u))
            dirs.append(u)
    return np.array(poses).reshape(-1, 4, 4), np.array(dirs).reshape(-1, 3)


def _across(direction: np.ndarray, centre: np.ndarray, z: np.ndarray, cameras: list[np.ndarray]) -> float:
    """In [-1, 1]: minus the mean cosine between ``direction`` and the table-plane directions from ``centre``
    to each camera (1: the base stands straight across from the cameras)."""
    cos = []
    for c in cameras:
        d = c - centre
        d = d - np.dot(d, z) * z
        n = np.linalg.norm(d)
        if n > 1e-6:
            cos.append(float(np.dot(direction, d / n)))
    return -float(np.mean(cos)) if cos else 0.0


def _spread(candidates: np.ndarray, n: int) -> np.ndarray:
    """Up to ``n`` entries of ``candidates`` (sorted ints), evenly spread."""
    if len(candidates) <= n:
        return candidates
    return candidates[np.unique(np.linspace(0, len(candidates) - 1, n).round().astype(int))]


def _moved(scene: RobotScene, T_world_robotbase: np.ndarray) -> RobotScene:
    """``scene`` with the arm's base at ``T_world_robotbase``, on copies of its models: the arm's root body is
    where the base frame puts it (the URDF root link has no origin of its own), so moving it moves the base."""
    T = np.asarray(T_world_robotbase, dtype=np.float64)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3]).reshape(9))
    model, ik_model = copy.deepcopy(scene.model), copy.deepcopy(scene.ik_model)
    root = scene.ik_model.body(1).name
    for m in (model, ik_model):
        b = m.body(root).id
        m.body_pos[b], m.body_quat[b] = T[:3, 3], quat
    return dataclasses.replace(
        scene, model=model, data=mujoco.MjData(model), ik_model=ik_model, T_robotbase_world=invert_transform(T)
    )


def rank_robot_bases(
    episode: Episode,
    side: str,
    T_world_table: np.ndarray,
    views: ViewsArg,
    *,
    hand: HandReplay | None = None,
    models: OverlayModels | None = None,
    arm: str | Path = "ur5",
    hand_urdf: str | Path | None = None,
    params: BaseChoiceParams = BaseChoiceParams(),
) -> list[BaseCandidate]:
    """Every candidate base, best first (verified ones first; see the module docstring).

    ``views``: the views being rendered (``Camera`` list or ``{name: Camera}``); ``hand``: the replayed
    hand (``q`` (n, 16), ``T_world_wrist`` (n, 4, 4), e.g. an ``EpisodeSolution``), default the measured wrists
    with the default wrist offset and an open hand (the occlusion then only approximates the replay's);
    ``models``: the episode's ``OverlayModels`` (object meshes; default ``OverlayModels.for_episode``);
    ``arm`` / ``hand_urdf``: as :func:`~robopaint_studio.render.playback.build_robot_scene`."""
    named = named_views(views)
    if not named:
        raise ValueError("rank_robot_bases needs at least one view")
    if models is None:
        from ..overlay.overlay_models import OverlayModels

        models = OverlayModels.for_episode(episode)
    target = _measured_hand(episode, side) if hand is None else hand
    q_hand = np.asarray(target.q, dtype=np.float64)
    T_wrist = np.asarray(target.T_world_wrist, dtype=np.float64)
    p = params

    T_default = episode_robot_base(episode, side, T_world_table)
    measured = episode.hands[side].handpose()[:, :3]  # the default placement's wrists
    ring, dirs = candidate_bases(T_world_table, measured, radii_m=p.radii_m, n_angles=p.n_angles)
    z = T_world_table[:3, 2]
    centre = workspace_centre(T_world_table, measured)
    d0 = T_default[:3, 3] - centre
    bases = np.concatenate([T_default[None], ring])
    directions = np.concatenate([(d0 / max(np.linalg.norm(d0), 1e-9))[None], dirs])

    def build(T_base: np.ndarray) -> RobotScene:
        return build_robot_scene(models, T_world_robotbase=T_base, T_world_table=T_world_table, arm=arm,
                                 side=side, hand_urdf=hand_urdf)  # fmt: skip

    scene = build(T_default)
    poses, valid = {}, {}
    for obj in episode.objects:
        if obj.name in scene.object_names:
            poses[obj.name], valid[obj.name] = obj.pose_and_valid(slice(None))

    # keep clear of the objects (where they stand) and the cameras
    cameras = [np.asarray(v.T_world_cam)[:3, 3] for _, v in named]
    obstacles = [T[ok][:, :3, 3] for T, ok in ((poses[n], valid[n]) for n in poses) if ok.any()]
    obj_xy = np.concatenate(obstacles) if obstacles else np.zeros((0, 3))
    obj_xy = obj_xy - np.outer((obj_xy - centre) @ z, z)

    def clear(T_base: np.ndarray) -> bool:
        b = T_base[:3, 3]
        if len(obj_xy) and np.linalg.norm(obj_xy - b, axis=1).min() < p.object_clearance_m:
            return False
        return all(np.linalg.norm(c - b) >= p.camera_clearance_m for c in cameras)

    keep = [k for k in range(len(bases)) if clear(bases[k])] or list(range(len(bases)))

    finite = np.flatnonzero(np.isfinite(T_wrist).all(axis=(1, 2)))
    reach_frames = _spread(finite, p.n_reach_frames)
    score_at = _spread(np.arange(len(reach_frames)), p.n_score_frames)
    score_frames = reach_frames[score_at]

    def cost(hidden: float, reachable: float, across: float) -> float:
        occl = 1.0 if np.isnan(hidden) else hidden  # not rendered: worse than any rendered one
        return occl + p.reach_weight * (1.0 - reachable) + p.across_weight * (1.0 - across) / 2

    screened: list[BaseCandidate] = []
    with OcclusionMeter.for_scene(scene, max_width=p.max_width) as meter:
        for k in keep:
            moved = _moved(scene, bases[k])
            traj = solve_arm_ik(moved, T_wrist[reach_frames], params=p.screen_ik)
            reachable = float(traj.reachable.mean()) if len(traj.reachable) else 0.0
            across = _across(directions[k], centre, z, cameras)
            report, hidden = None, float("nan")
            if reachable >= p.min_reachable:
                sub = RobotPlayback(
                    moved, q_hand[reach_frames], T_wrist[reach_frames], traj,
                    {n: T[reach_frames] for n, T in poses.items()}, {n: v[reach_frames] for n, v in valid.items()},
                )  # fmt: skip
                report = meter.report(sub, named, score_at, frame_ids=score_frames)
                hidden = report.mean_hidden()
            screened.append(BaseCandidate(bases[k], cost(hidden, reachable, across), hidden, reachable, across,
                                          False, report))  # fmt: skip
        screened.sort(key=lambda c: c.cost)

        verified: list[BaseCandidate] = []
        for c in screened[: max(0, p.verify)]:
            pb = RobotPlayback.solve(build(c.T_world_robotbase), episode, target)
            reachable = float(pb.arm.reachable.mean())
            report = meter.report(pb, named, score_frames)
            hidden = report.mean_hidden()
            verified.append(dataclasses.replace(
                c, cost=cost(hidden, reachable, c.across), hidden=hidden, reachable=reachable, verified=True,
                report=report, playback=pb,
            ))  # fmt: skip
    verified.sort(key=lambda c: c.cost)
    return verified + screened[len(verified) :]


def choose_robot_base(
    episode: Episode,
    side: str,
    T_world_table: np.ndarray,
    views: ViewsArg = (),
    *,
    hand: HandReplay | None = None,
    models: OverlayModels | None = None,
    arm: str | Path = "ur5",
    hand_urdf: str | Path | None = None,
    params: BaseChoiceParams = BaseChoiceParams(),
) -> np.ndarray:
    """``T_world_robotbase`` (4, 4) for rendering ``views``: the best of :func:`rank_robot_bases`; without
    views, the default placement :func:`~robopaint_studio.render.placement.episode_robot_base`."""
    if not named_views(views):
        return episode_robot_base(episode, side, T_world_table)
    ranked = rank_robot_bases(episode, side, T_world_table, views, hand=hand, models=models, arm=arm,
                              hand_urdf=hand_urdf, params=params)  # fmt: skip
    return np.array(ranked[0].T_world_robotbase)
