"""The physics check of a retargeted episode, end to end: :func:`check_physics`.

Which hand and object: the hand whose glove reports contact in the most frames (else the first retargeted
hand), and the tracked object nearest that hand's wrist over those contact frames (else over all frames).
Every tracked object with a mesh is simulated (the others are left out, with a note); the manipulated one must
have a mesh. The simulation starts at the manipulated object's first valid recorded pose (each other object at
its own first valid pose) and never drives an object again.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import cast

import numpy as np

from ..episode import estimate_table_pose
from ..episode.reader import Episode
from ..models.dexh13 import DexH13Model, Side
from ..models.objects import find_object_mesh
from ..retarget import RetargetResult
from ..retarget.evaluate import HandResult
from .errors import PhysicsInputError
from .measures import contact_error, judge, object_deviation, pad_agreement, penetration_depth
from .params import PhysicsParams, physics_params_for_preset
from .replay import replay
from .result import PhysicsCheck
from .scene import PhysicsScene

__all__ = ["attach_physics", "check_physics", "manipulated_hand"]


def manipulated_hand(result: RetargetResult) -> str:
    """The side whose glove reports contact in the most frames (ties and no contact: the first hand)."""
    if not result.hands:
        raise PhysicsInputError(f"{result.source}: no retargeted hand to simulate")
    return max(result.hands, key=lambda s: int(result.hands[s].pair_in_contact.any(axis=1).sum()))


def _manipulated_object(tracks: Mapping[str, tuple[np.ndarray, np.ndarray]], hand: HandResult) -> str:
    contact = hand.pair_in_contact.any(axis=1)
    wrist = hand.T_measured[:, :3, 3]
    best, best_d = "", np.inf
    for name, (T, valid) in tracks.items():
        frames = valid & contact if (valid & contact).any() else valid
        if not frames.any():
            continue
        d = float(np.nanmean(np.linalg.norm(T[frames, :3, 3] - wrist[frames], axis=1)))
        if d < best_d:
            best, best_d = name, d
    return best


@functools.lru_cache(maxsize=4)
def _taxel_positions(side: Side, hand_urdf: str | None) -> dict[str, np.ndarray]:
    """Per DexH13 pad, its taxels' positions (K, 3) in the pad frame: loaded once per model (a URDF parse),
    not once per checked episode."""
    dex = DexH13Model.load(side=side, urdf_path=hand_urdf)
    return {p: dex.taxel_poses(p)[:, :3, 3] for p in dex.pad_names}


def _pair_geometry(
    hand: HandResult, side: Side, pad_names: tuple[str, ...], hand_urdf: str | Path | None
) -> tuple[np.ndarray, np.ndarray]:
    """``(pad index (M,), DexH13 taxel position in its pad frame (M, 3))`` of every correspondence pair."""
    local = _taxel_positions(side, None if hand_urdf is None else str(Path(hand_urdf).resolve()))
    corr = hand.correspondence
    index = {p: k for k, p in enumerate(pad_names)}
    pads = np.array([index[p] for p in corr.dex_link])
    return pads, np.stack([local[p][t] for p, t in zip(corr.dex_link, corr.dex_taxel, strict=True)])


def attach_physics(result: RetargetResult, check: PhysicsCheck) -> None:
    """Put ``check``'s numbers into ``result`` (its hand's DF-2R ``metrics``: the per-frame arrays and the
    summary attributes, :data:`~.result.SUMMARY_FIELDS`, plus ``physics_params_hash``)."""
    summary = {**check.summary(), "physics_params_hash": check.params_hash}
    result.add_hand_metrics(check.side, frame_metrics=check.frame_arrays(), summary=summary)


def check_physics(
    episode: Episode,
    result: RetargetResult,
    *,
    params: PhysicsParams | None = None,
    side: str | None = None,
    object_meshes: Mapping[str, str | Path] | None = None,
    T_world_table: np.ndarray | None = None,
    hand_urdf: str | Path | None = None,
    cancel: Callable[[], bool] | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> PhysicsCheck:
    """Replay ``result`` (a retargeting of ``episode``) with its object in MuJoCo and measure it.

    ``params``: default the ``[physics]`` table of the preset the result was made with (the defaults for a
    preset that does not exist, e.g. "custom"; :class:`PhysicsInputError` naming the file for a bad table).
    ``side``: default :func:`manipulated_hand`. ``object_meshes``: ``{track name: mesh file}`` (default
    ``assets/objects/<name>.*``). ``T_world_table``: default
    :func:`~robopaint_studio.episode.estimate_table_pose`. ``cancel()`` / ``progress(done, total)``
    as :func:`~.replay.replay`. :class:`PhysicsInputError` when the episode cannot be simulated.
    """
    t0 = time.perf_counter()
    if params is None:  # a bad [physics] table is refused, never replaced by the defaults behind the user's back
        params = physics_params_for_preset(result.preset, unknown_ok=True)
    side = side or manipulated_hand(result)
    if side not in result.hands:
        raise PhysicsInputError(f"{episode.path}: no retargeted {side} hand (have {', '.join(result.hands)})")
    hand = result.hands[side]
    tracks = {o.name: o.pose_and_valid() for o in episode.objects}
    meshes, notes = {}, []
    for o in episode.objects:
        given = (object_meshes or {}).get(o.name)
        mesh = Path(given) if given is not None else find_object_mesh([o.name, o.object_id])
        if mesh is None:
            notes.append(f"object {o.name!r} has no mesh: not simulated")
        elif tracks[o.name][1].any():
            meshes[o.name] = mesh
    target = _manipulated_object({k: v for k, v in tracks.items() if k in meshes}, hand)
    if not target:
        raise PhysicsInputError(
            f"{episode.path}: no tracked object with a mesh and a valid pose (expected /objects/<name> tracks "
            f"and a mesh assets/objects/<name>.obj or given by path)"
        )
    starts = {name: int(np.flatnonzero(tracks[name][1])[0]) for name in meshes}
    scene = PhysicsScene.build(
        side=side,
        objects={name: (meshes[name], tracks[name][0][starts[name]]) for name in meshes},
        T_world_table=estimate_table_pose(episode) if T_world_table is None else T_world_table,
        params=params,
        frame_period_s=1.0 / episode.fps,
        hand_urdf=hand_urdf,
    )
    sim = replay(
        scene, q=hand.q, T_world_wrist=hand.T_world_wrist, start=starts[target], object_name=target,
        cancel=cancel, progress=progress,
    )  # fmt: skip
    T_rec, valid = tracks[target]
    pos_dev, rot_dev = object_deviation(sim.T_world_obj[target], T_rec, valid)
    moved = np.linalg.norm(T_rec[:, :3, 3] - T_rec[starts[target], :3, 3], axis=1) * 1000.0
    moved[~valid] = np.nan
    sim_contact = np.array([len(c.depth) > 0 for c in sim.contacts])
    pair_pad, pair_local = _pair_geometry(hand, cast(Side, side), scene.pad_names, hand_urdf)
    in_contact = np.asarray(hand.pair_in_contact, bool).copy()
    in_contact[: sim.start] = False
    verdict = judge(
        pos_dev_mm=pos_dev, rot_dev_deg=rot_dev, recorded_moved_mm=moved, sim_contact=sim_contact, params=params
    )
    return PhysicsCheck(
        side=side,
        object_name=target,
        n_frames=episode.n_frames,
        object_pos_dev_mm=pos_dev,
        object_rot_dev_deg=rot_dev,
        contact_error_mm=contact_error(
            sim.contacts, pad_pos=sim.pad_pos, pad_rot=sim.pad_rot, pair_in_contact=in_contact,
            pair_pad=pair_pad, pair_local=pair_local,
        ),  # fmt: skip
        penetration_mm=penetration_depth(sim.contacts),
        sim_contact=sim_contact,
        pad_agreement=pad_agreement(sim.contacts, pair_in_contact=in_contact, pair_pad=pair_pad),
        T_world_obj_sim=sim.T_world_obj[target],
        success=verdict.success,
        reason=verdict.reason,
        drop_frame=verdict.drop_frame,
        params_hash=params.hash(),
        seconds=time.perf_counter() - t0,
        notes=notes,
    )
