"""What one hand's retargeting solves: the problem (DexH13 kinematics + the glove -> DexH13 taxel
correspondence) and its inputs, the glove targets of every frame of an episode (parameter-independent,
computed once; the solver only reads them).

    problem = RetargetProblem.load(side)                       # DexH13 FK/Jacobians + correspondence
    inputs  = EpisodeInputs.from_episode(episode, problem)     # glove keypoints/taxels/forces, objects, all frames
    frame   = inputs.frame(i)                                   # one frame's FrameInputs

World frame, metres, newtons. A frame whose joints or wrist pose are not finite takes the last good frame's
(:func:`carry_forward`): the solver's linear algebra never meets a NaN.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robopaint_studio.episode.table import estimate_table_pose
from robopaint_studio.geometry import invert_transform
from robopaint_studio.models.dexh13 import DexH13Model
from robopaint_studio.models.glove import GLOVE_JOINT_NAMES, GloveModel
from robopaint_studio.models.hand_kinematics import HandKinematics
from robopaint_studio.models.objects import find_object_mesh
from robopaint_studio.retarget.correspondence import Correspondence, build_default_correspondence
from robopaint_studio.retarget.errors import RetargetInputError
from robopaint_studio.retarget.keypoints import GloveFrames, GloveKeypointModel
from robopaint_studio.retarget.object_hulls import TABLE, ObjectHulls, object_hulls
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.tactile import force_weight, gather_glove_forces, normalised_force

if TYPE_CHECKING:
    from robopaint_studio.episode import Episode

__all__ = ["EpisodeInputs", "FrameInputs", "RetargetProblem", "carry_forward", "pair_weights"]


class RetargetProblem:
    """One hand's retargeting setup: the DexH13 kinematics and the glove -> DexH13 taxel correspondence
    (a :class:`~robopaint_studio.retarget.correspondence.Correspondence`, or anything with its ``glove_flat``,
    ``dex_flat``, ``weight`` arrays). Owns one pinocchio ``Data`` (in ``kin``): one thread at a time."""

    def __init__(self, dex: DexH13Model, correspondence: Correspondence, *, glove: GloveModel | None = None) -> None:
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
        hand_urdf: str | Path | None = None,
        glove_urdf: str | Path | None = None,
        correspondence: Correspondence | None = None,
    ) -> RetargetProblem:
        """Our (or the given) DexH13 and glove models of ``side`` and the default correspondence."""
        dex = DexH13Model.load(side=side, urdf_path=hand_urdf)  # type: ignore[arg-type]
        glove = GloveModel.load(side=side, urdf_path=glove_urdf)  # type: ignore[arg-type]
        if correspondence is None:
            correspondence = build_default_correspondence(glove, dex)
        return cls(dex, correspondence, glove=glove)

    def copy(self) -> RetargetProblem:
        """The same models and correspondence with kinematics of its own (own pinocchio ``Data``), for a
        second thread."""
        return RetargetProblem(self.dex, self.correspondence, glove=self.glove)

    @property
    def keypoints(self) -> GloveKeypointModel:
        """The glove's batched keypoint model (built on first use)."""
        if self._keypoints is None:
            if self.glove is None:
                raise ValueError("this problem has no glove model")
            self._keypoints = GloveKeypointModel(self.glove)
        return self._keypoints


@dataclass
class FrameInputs:
    """One frame's targets (world frame, metres): glove ``tip_pos`` / ``tip_dir`` (4, 3) in DexH13 tip order,
    ``pair_pos`` (P, 3) the glove taxel of every correspondence pair, ``pair_force`` (P,) its normal force (N,
    absolute), the measured wrist ``T_world_wrist`` (4, 4); the objects of the penetration term: their
    ``hulls`` and poses ``T_object_world`` (K, 4, 4; world -> object; NaN where the object's pose is not valid
    in this frame), None without objects."""

    problem: RetargetProblem
    tip_pos: np.ndarray
    tip_dir: np.ndarray
    pair_pos: np.ndarray
    pair_force: np.ndarray
    T_world_wrist: np.ndarray
    index: int = 0
    #: precomputed pair weights (force weight x correspondence weight) for this frame, or None
    pair_w: np.ndarray | None = None
    hulls: ObjectHulls | None = None
    T_object_world: np.ndarray | None = None


@dataclass
class EpisodeInputs:
    """The parameter-independent precompute of one hand over an episode: (n, ...) arrays as in
    :class:`FrameInputs` (``T_object_world`` (n, K, 4, 4)). ``key`` names the episode and hand for a result
    cache; ``notes`` say what the penetration term leaves out (objects without a usable mesh)."""

    problem: RetargetProblem
    key: str
    tip_pos: np.ndarray
    tip_dir: np.ndarray
    pair_pos: np.ndarray
    pair_force: np.ndarray
    T_world_wrist: np.ndarray
    hulls: ObjectHulls | None = None
    T_object_world: np.ndarray | None = None
    notes: tuple[str, ...] = ()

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
            self.hulls,
            None if self.T_object_world is None else self.T_object_world[i],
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
        cls, episode: Episode, problem: RetargetProblem, *, frames: slice | None = None, key: str | None = None
    ) -> EpisodeInputs:
        """Read one hand of a DF-2 :class:`~robopaint_studio.episode.Episode` (the problem's side): joints by
        name, wrist poses, per-taxel tactile (normal component) of the correspondence's pads. A frame whose
        joints or wrist pose are not finite (a NaN, a quaternion of zero length) takes the last good frame's
        (the episode's anomalies name those frames); non-finite forces count as no contact."""
        hand = episode.hands[problem.side]
        sel = slice(None) if frames is None else frames
        where = f"{getattr(episode, 'path', 'episode')}:{hand.paths.joints}"
        Q = carry_forward(hand.joints_by_name(list(GLOVE_JOINT_NAMES), sel), where, "joint angles")
        where = f"{getattr(episode, 'path', 'episode')}:{hand.paths.handpose}"
        T = carry_forward(hand.T_world_wrist(sel), where, "wrist poses")
        force = None
        if hand.tactile_layout is not None and problem.correspondence is not None:
            corr = problem.correspondence
            pads = [p for p in dict.fromkeys(corr.glove_pad.tolist()) if p in hand.tactile_layout.names]
            per_pad = hand.tactile(sel, pads=pads)
            force = np.nan_to_num(np.abs(gather_glove_forces(per_pad, problem.correspondence)[..., 2]),
                                  nan=0.0, posinf=0.0, neginf=0.0)  # fmt: skip
        k = key if key is not None else f"{getattr(episode, 'path', 'episode')}:{problem.side}:{sel}"
        inputs = cls.from_arrays(problem, Q, T, force, key=k)
        meshes, poses = {}, {}
        for o in episode.objects:
            mesh = find_object_mesh([o.name, o.object_id])
            if mesh is not None:
                meshes[o.name] = mesh
                poses[o.name] = np.where(o.valid(sel)[:, None, None], o.T_world_obj(sel), np.nan)
        placed = any(o.valid().any() for o in episode.objects)  # the table is where they rest: else unknown
        hulls, notes = object_hulls(meshes, table=placed)
        if hulls is None:
            return dataclasses.replace(inputs, notes=tuple(notes))
        if placed:
            poses[TABLE] = np.broadcast_to(estimate_table_pose(episode), (len(Q), 4, 4))
        T_world_object = np.stack([poses[name] for name in hulls.names], axis=1)  # (n, K, 4, 4)
        return dataclasses.replace(
            inputs, hulls=hulls, T_object_world=invert_transform(T_world_object), notes=tuple(notes)
        )


def carry_forward(rows: np.ndarray, where: str, what: str) -> np.ndarray:
    """``rows`` (n, ...) with every non-finite row replaced by the last finite one before it (the first finite
    one for leading rows): the solver's linear algebra must never meet a NaN. ``RetargetInputError`` (naming
    ``where``, the file and HDF5 path, and ``what``) when no row is finite."""
    good = np.isfinite(rows.reshape(len(rows), -1)).all(axis=1)
    if good.all():
        return rows
    if not good.any():
        raise RetargetInputError(f"{where}: no frame has finite {what} (expected at least one)")
    rows = rows.copy()
    first = int(np.argmax(good))
    rows[:first] = rows[first]
    for i in range(first + 1, len(rows)):
        if not good[i]:
            rows[i] = rows[i - 1]
    return rows


def pair_weights(pair_force: np.ndarray, problem: RetargetProblem, params: RetargetParams) -> np.ndarray:
    """(..., P) tactile pair weights: correspondence weight x force_weight(clip(F / force_full_scale, 0, 1))."""
    F = normalised_force(pair_force, full_scale=params.force_full_scale, totals=True)
    return problem.pair_weight * force_weight(F, k=params.force_k, f0=params.force_f0)
