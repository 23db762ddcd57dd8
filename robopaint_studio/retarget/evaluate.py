"""Tactile synthesis and metrics of a solved hand: what :func:`~robopaint_studio.retarget.pipeline.retarget_episode`
reports and writes, and what the workstation plots after every solve (:func:`frame_errors`).

Tactile synthesis: for each correspondence pair, delta = the distance after solving between the glove taxel
(scaled about the wrist by ``hand_scale``, exactly the target the solver saw) and its DexH13 taxel; the glove
force vector, attenuated by ``tactile_gain * attenuation(delta)``, becomes the DexH13 taxel's signal (see
:func:`~robopaint_studio.retarget.tactile.synthesize_dex_tactile`).

Metrics (:mod:`~robopaint_studio.retarget.metrics`): fingertip position (mm) and direction (deg) errors
against the (scaled) glove keypoints; tactile contact error (mm) over the pairs whose glove taxel is in
contact (normal force above :data:`~robopaint_studio.retarget.tactile.CONTACT_THRESHOLD`); joints at limits;
coupling violation (rad); and penetration (mm) of the DexH13 taxels into the tracked objects whose shape is
known (the bundled "bottle" and "cup", analytic SDFs from :mod:`robopaint_studio.models.objects`; callers may
add others through ``sdfs``). An object of unknown shape is reported as "not computed", never guessed;
frames where the tracker flags the object invalid give NaN.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from robopaint_studio.episode.errors import EpisodeError
from robopaint_studio.episode.inspect import hand_input_anomalies
from robopaint_studio.episode.tactile import PadFrames, TactileLayout, encode_pads
from robopaint_studio.models.dexh13 import DEXH13_JOINT_NAMES
from robopaint_studio.models.objects import RevolvedShape, bottle_shape, cup_shape
from robopaint_studio.retarget.correspondence import Correspondence
from robopaint_studio.retarget.episode_solver import EpisodeSolution
from robopaint_studio.retarget.jobs import RetargetSession
from robopaint_studio.retarget.metrics import (
    EpisodeMetrics,
    coupling_violation,
    fingertip_errors,
    joints_at_limits,
    penetration_depth,
    tactile_contact_error,
)
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.tactile import (
    CONTACT_THRESHOLD,
    dex_tactile_layout,
    dex_tactile_pads,
    synthesize_dex_tactile,
)

if TYPE_CHECKING:
    from robopaint_studio.episode import Episode

__all__ = [
    "ROBOT_MODEL",
    "FrameErrors",
    "HandResult",
    "ObjectTrackArrays",
    "Sdf",
    "evaluate_hand",
    "frame_errors",
    "known_object_sdfs",
    "object_tracks",
    "penetration",
    "robot_description",
]

ROBOT_MODEL = "dexh13"
#: frames per block when transforming taxels into object frames (bounds memory on long episodes)
_PENETRATION_BLOCK = 64

#: a signed distance function: (N, 3) points in the object frame (m) -> (N,) distances (m, negative inside)
Sdf = Callable[[np.ndarray], np.ndarray]
#: one tracked object read once: (name, ``T_world_obj`` (n, 4, 4), ``valid`` (n,) bool)
ObjectTrackArrays = tuple[str, np.ndarray, np.ndarray]


def robot_description(side: str) -> str:
    """The robot hand model's name as DF-2R hand groups carry it (``dexh13_hand_right_description``)."""
    return f"{ROBOT_MODEL}_hand_{side}_description"


def _bounded_revolved_sdf(shape: RevolvedShape) -> Sdf:
    """``shape.sdf`` evaluated only inside the shape's bounding cylinder (points outside it are outside the
    solid: any positive value is right for a penetration depth), which keeps 1140 taxels x n frames cheap."""
    r, h = float(shape.radius), float(shape.height)

    def sdf(points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.ones(len(p))
        near = (np.hypot(p[:, 0], p[:, 1]) <= r) & (p[:, 2] >= 0.0) & (p[:, 2] <= h)
        if near.any():
            out[near] = shape.sdf(p[near])
        return out

    return sdf


def known_object_sdfs() -> dict[str, Sdf]:
    """``{object name: sdf}`` of the objects whose shape the project knows: the bundled bottle and cup
    (:mod:`robopaint_studio.models.objects`, the profiles the sample generator uses; object frame at the base
    centre, z up; negative inside)."""
    return {"bottle": _bounded_revolved_sdf(bottle_shape()), "cup": _bounded_revolved_sdf(cup_shape())}


@dataclass
class HandResult:
    """One hand of a retargeted episode (arrays have n = the episode's frame count as first axis)."""

    side: str
    description: str
    source_description: str
    joint_names: tuple[str, ...]
    q: np.ndarray
    T_world_wrist: np.ndarray
    T_measured: np.ndarray
    tactile: np.ndarray
    tactile_layout: TactileLayout
    losses: dict[str, np.ndarray]
    iterations: np.ndarray
    converged: np.ndarray
    frame_metrics: dict[str, np.ndarray]
    metrics: EpisodeMetrics
    #: how penetration was measured, or why it was not ("not computed: ...")
    penetration: str
    #: the glove -> DexH13 taxel pairs (NN_Dex) and which of them were in contact per frame (n, M) bool (the
    #: glove pad's force over the contact threshold): what a physics check measures its contact error on
    correspondence: Correspondence
    pair_in_contact: np.ndarray
    notes: list[str] = field(default_factory=list)


def object_tracks(episode: Episode) -> list[ObjectTrackArrays]:
    """``[(name, T_world_obj (n, 4, 4), valid (n,))]`` read once."""
    return [(o.name, o.T_world_obj(), o.valid()) for o in episode.objects]


def penetration(
    taxels_world: np.ndarray,
    objects: list[ObjectTrackArrays],
    sdfs: Mapping[str, Sdf],
) -> tuple[np.ndarray | None, dict[str, np.ndarray], str]:
    """Per-frame deepest penetration (m) of the DexH13 taxels over the known objects, per object, and how."""
    n = taxels_world.shape[0]
    known = [(name, T, v) for name, T, v in objects if name in sdfs]
    unknown = sorted({name for name, _, _ in objects if name not in sdfs})
    if not known:
        why = "no tracked object in the episode" if not objects else f"no known shape for {', '.join(unknown)}"
        return None, {}, f"not computed: {why}"
    per_object: dict[str, np.ndarray] = {}
    for name, T, valid in known:
        depth = np.full(n, np.nan)
        good = valid & np.isfinite(T).all(axis=(1, 2))
        for a in range(0, n, _PENETRATION_BLOCK):
            idx = np.flatnonzero(good[a : a + _PENETRATION_BLOCK]) + a
            if not len(idx):
                continue
            R = T[idx, :3, :3]
            t = T[idx, :3, 3]
            local = np.matmul(taxels_world[idx] - t[:, None, :], R)  # rows (p - t) R = (R^T (p - t))^T
            depth[idx] = penetration_depth(local, sdfs[name])
        per_object[name] = depth
    combined = np.fmax.reduce(np.stack(list(per_object.values())), axis=0)  # NaN only where every object is
    how = f"DexH13 taxels into {', '.join(per_object)}"
    if unknown:
        how += f"; not computed for {', '.join(unknown)} (no known shape)"
    return combined, per_object, how


@dataclass(frozen=True)
class FrameErrors:
    """Per-frame errors of a solved hand against its glove targets: ``tip_pos_mm`` (n, 4) and ``tip_dir_deg``
    (n, 4) per fingertip, ``contact_error_mm`` (n,) mean over in-contact taxel pairs (NaN: none),
    ``in_contact`` (n, M) bool, and what they came from: ``fk`` (the DexH13 forward kinematics) and the
    scaled taxel-pair targets ``pair_target`` (n, M, 3) / DexH13 taxels ``dex_pairs`` (n, M, 3), metres."""

    tip_pos_mm: np.ndarray
    tip_dir_deg: np.ndarray
    contact_error_mm: np.ndarray
    in_contact: np.ndarray
    fk: dict[str, np.ndarray]
    pair_target: np.ndarray
    dex_pairs: np.ndarray


def frame_errors(session: RetargetSession, side: str, sol: EpisodeSolution, params: RetargetParams) -> FrameErrors:
    """The cheap part of :func:`evaluate_hand` (no tactile synthesis, no penetration): what the workstation
    plots after every solve."""
    inputs = session.inputs[side]
    problem = inputs.problem
    fk = problem.kin.batch_forward(sol.q, sol.T_world_wrist)
    c = inputs.T_world_wrist[:, None, :3, 3]
    s = float(params.hand_scale)
    tip_target = c + s * (inputs.tip_pos - c)
    pair_target = c + s * (inputs.pair_pos - c)
    dex_pairs = fk["taxels"][:, problem.dex_flat]
    tip_pos_mm, tip_dir_deg = fingertip_errors(tip_target, fk["tip_pos"], inputs.tip_dir, fk["tip_dir"])
    in_contact = inputs.pair_force > CONTACT_THRESHOLD
    contact_mm = tactile_contact_error(pair_target, dex_pairs, in_contact)
    return FrameErrors(tip_pos_mm, tip_dir_deg, contact_mm, in_contact, fk, pair_target, dex_pairs)


def evaluate_hand(
    session: RetargetSession,
    side: str,
    sol: EpisodeSolution,
    params: RetargetParams,
    *,
    objects: list[ObjectTrackArrays] | None = None,
    sdfs: Mapping[str, Sdf] | None = None,
) -> HandResult:
    """Tactile synthesis and metrics of one solved hand (``sol``: an :class:`EpisodeSolution`)."""
    episode = session.episode
    inputs = session.inputs[side]
    problem = inputs.problem
    dex = problem.dex
    corr = problem.correspondence
    hand = episode.hands[side]
    n = len(inputs)
    notes = [f"{a.message} ({a.where}): those frames reuse the last good frame's" for a in hand_input_anomalies(hand)]

    errors = frame_errors(session, side, sol, params)
    fk, pair_target, dex_pairs, in_contact = errors.fk, errors.pair_target, errors.dex_pairs, errors.in_contact
    tip_pos_mm, tip_dir_deg, contact_mm = errors.tip_pos_mm, errors.tip_dir_deg, errors.contact_error_mm

    # tactile synthesis
    layout = dex_tactile_layout(dex)
    delta = np.linalg.norm(pair_target - dex_pairs, axis=-1)  # (n, M) metres
    glove_layout = hand.tactile_layout
    if glove_layout is None:
        notes.append("glove has no decodable tactile: DexH13 tactile written as zeros")
        per_pad: dict[str, PadFrames] = {}
    else:
        pads = [p for p in dict.fromkeys(corr.glove_pad.tolist()) if p in glove_layout.names]
        missing = sorted(set(corr.glove_pad.tolist()) - set(pads))
        if missing:
            notes.append(f"glove pads {', '.join(missing)} absent: their DexH13 counterparts read 0")
        per_pad = hand.tactile(pads=pads)
    if per_pad:
        try:
            dex_tac = synthesize_dex_tactile(per_pad, corr, delta, dex, params)
        except ValueError as exc:
            raise EpisodeError(
                episode.label,
                hand.paths.tactile or hand.paths.group,
                "glove pads of the glove model's sizes",
                found=str(exc),
            ) from None
    else:
        counts = dex.taxel_counts()
        dex_tac = {link: np.zeros((n, counts[link], 3)) for link in dex.pad_names}
    tactile = encode_pads(layout, dex_tactile_pads(dex_tac), n)

    pen, pen_objects, pen_how = penetration(
        fk["taxels"], objects if objects is not None else [], sdfs if sdfs is not None else {}
    )
    q = sol.q
    at_limits = joints_at_limits(q, dex.lower, dex.upper)
    coupling = coupling_violation(q)
    frame_metrics = {
        "tip_pos_mm": tip_pos_mm,
        "tip_dir_deg": tip_dir_deg,
        "contact_error_mm": contact_mm,
        "contact_pairs": in_contact.sum(axis=1),
        "joints_at_limits": at_limits,
        "coupling_violation_rad": coupling,
        "penetration_mm": np.full(n, np.nan) if pen is None else pen * 1000.0,
        "wrist_offset_mm": np.linalg.norm(sol.T_world_wrist[:, :3, 3] - inputs.T_world_wrist[:, :3, 3], axis=-1)
        * 1000.0,
        # robot wrist vs the wrist prior's target T_meas @ T_offset (the glove-wrist -> robot-wrist offset)
        "wrist_prior_mm": np.linalg.norm(
            sol.T_world_wrist[:, :3, 3] - (inputs.T_world_wrist @ params.T_wrist_offset(side))[:, :3, 3], axis=-1
        )
        * 1000.0,
    }
    for name, depth in pen_objects.items():
        frame_metrics[f"penetration_mm_{name}"] = depth * 1000.0
    metrics = EpisodeMetrics.from_frames(
        tip_pos_mm=tip_pos_mm,
        tip_dir_deg=tip_dir_deg,
        contact_error_mm=contact_mm,
        joints_at_limits=at_limits,
        coupling_violation_rad=coupling,
        penetration_m=pen,
    )
    return HandResult(
        side=side,
        description=robot_description(side),
        source_description=hand.description,
        joint_names=DEXH13_JOINT_NAMES(side),
        q=q,
        T_world_wrist=sol.T_world_wrist,
        T_measured=inputs.T_world_wrist,
        tactile=tactile,
        tactile_layout=layout,
        losses={k: np.asarray(v) for k, v in sol.losses.items()},
        iterations=np.asarray(sol.iterations),
        converged=np.asarray(sol.converged),
        frame_metrics=frame_metrics,
        metrics=metrics,
        penetration=pen_how,
        correspondence=corr,
        pair_in_contact=in_contact,
        notes=notes,
    )
