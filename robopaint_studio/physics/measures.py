"""The measures of a physics replay, per frame, and the success rule (:func:`judge`).

All pure functions over arrays (metres and radians in, ``_mm`` / ``_deg`` out). NaN where a frame has
nothing to measure.

**Contact error, the paper's way** (RoboPaint's 3.86 mm): for every frame where the glove reports contact,
take the glove's in-contact taxels, map each onto the DexH13 by NN_Dex (the retargeting's correspondence), place
those DexH13 taxels on the *simulated* hand, and measure each one's distance to the nearest contact point the
simulation produced between the hand and the object. The frame's value is the mean over its in-contact taxels;
frames where the simulation has no hand-object contact at all have no value (they count against
:func:`pad_agreement` instead).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .params import PhysicsParams
from .replay import FrameContacts
from .result import PhysicsCheck

__all__ = [
    "PENETRATION_SPIKE_MM",
    "Verdict",
    "contact_error",
    "failure_frames",
    "judge",
    "object_deviation",
    "pad_agreement",
    "penetration_depth",
]

#: a hand-object penetration at least this deep (mm) is a spike worth a look: MuJoCo's soft contacts sink a
#: millimetre or two under a firm grip; deeper means the retargeted fingers are driven into the object
PENETRATION_SPIKE_MM = 5.0


def object_deviation(
    T_sim: np.ndarray, T_rec: np.ndarray, valid: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(position mm (n,), rotation deg (n,))`` of the simulated vs recorded object pose (both (n, 4, 4));
    NaN where the recording is not ``valid`` or either pose is not finite."""
    pos = np.linalg.norm(T_sim[:, :3, 3] - T_rec[:, :3, 3], axis=1) * 1000.0
    R = np.einsum("nji,njk->nik", T_rec[:, :3, :3], T_sim[:, :3, :3])  # R_rec^T R_sim
    cos = np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    rot = np.degrees(np.arccos(cos))
    bad = ~np.asarray(valid, bool) | ~np.isfinite(T_sim).all(axis=(1, 2)) | ~np.isfinite(T_rec).all(axis=(1, 2))
    pos[bad], rot[bad] = np.nan, np.nan
    return pos, rot


def penetration_depth(contacts: list[FrameContacts]) -> np.ndarray:
    """(n,) deepest hand-object penetration per frame (mm; 0 without contact)."""
    return np.array([max(0.0, float(c.depth.max())) * 1000.0 if len(c.depth) else 0.0 for c in contacts])


def contact_error(
    contacts: list[FrameContacts],
    *,
    pad_pos: np.ndarray,
    pad_rot: np.ndarray,
    pair_in_contact: np.ndarray,
    pair_pad: np.ndarray,
    pair_local: np.ndarray,
) -> np.ndarray:
    """(n,) the paper's contact error (mm; see the module text).

    ``pad_pos`` (n, P, 3) / ``pad_rot`` (n, P, 3, 3): the simulated pads' frames (world); ``pair_in_contact``
    (n, M) bool: the glove taxels in contact; ``pair_pad`` (M,) the pad index and ``pair_local`` (M, 3) the pad-frame
    position (m) of each pair's DexH13 taxel."""
    n = len(contacts)
    out = np.full(n, np.nan)
    for i in range(n):
        touching = np.flatnonzero(pair_in_contact[i])
        if not len(touching) or not len(contacts[i].pos) or not np.isfinite(pad_pos[i]).all():
            continue
        pads = pair_pad[touching]
        taxels = pad_pos[i, pads] + np.einsum("kab,kb->ka", pad_rot[i, pads], pair_local[touching])
        d = np.linalg.norm(taxels[:, None, :] - contacts[i].pos[None, :, :], axis=-1).min(axis=1)
        out[i] = float(d.mean()) * 1000.0
    return out


def pad_agreement(contacts: list[FrameContacts], *, pair_in_contact: np.ndarray, pair_pad: np.ndarray) -> np.ndarray:
    """(n,) fraction of the pads the glove reports in contact (those with an in-contact taxel, mapped to the
    DexH13) that touch the object in the simulation; NaN without glove contact."""
    n = len(contacts)
    out = np.full(n, np.nan)
    for i in range(n):
        glove = set(pair_pad[pair_in_contact[i]].tolist())
        if glove:
            out[i] = len(glove & set(contacts[i].pad.tolist())) / len(glove)
    return out


def failure_frames(check: PhysicsCheck, params: PhysicsParams) -> dict[str, np.ndarray]:
    """The frames of ``check`` (run with ``params``) a reviewer should look at, by why (each sorted, possibly
    empty): ``drop`` the frame the object fell away; ``deviation`` / ``rotation`` frames where the simulated
    object is further from the recording than the success rule's follow tolerances; ``penetration`` frames with
    a penetration of :data:`PENETRATION_SPIKE_MM` or more."""
    pos = np.nan_to_num(np.asarray(check.object_pos_dev_mm, np.float64), nan=0.0)
    rot = np.nan_to_num(np.asarray(check.object_rot_dev_deg, np.float64), nan=0.0)
    pen = np.nan_to_num(np.asarray(check.penetration_mm, np.float64), nan=0.0)
    return {
        "drop": np.array([] if check.drop_frame is None else [int(check.drop_frame)], dtype=np.int64),
        "deviation": np.flatnonzero(pos > params.follow_pos_mm),
        "rotation": np.flatnonzero(rot > params.follow_rot_deg),
        "penetration": np.flatnonzero(pen >= PENETRATION_SPIKE_MM),
    }


class Verdict(NamedTuple):
    """``success``; ``reason``: why not ("" on success); ``drop_frame``: the first frame the object fell
    away from the hand (None: it never did); ``manipulation`` (n,) bool: the frames judged."""

    success: bool
    reason: str
    drop_frame: int | None
    manipulation: np.ndarray


def judge(
    *,
    pos_dev_mm: np.ndarray,
    rot_dev_deg: np.ndarray,
    recorded_moved_mm: np.ndarray,
    sim_contact: np.ndarray,
    params: PhysicsParams,
) -> Verdict:
    """The success rule. The *manipulation* is every frame from the first where the recorded object is
    ``moved_mm`` from where it started to the last such frame. The replay succeeds when

    1. through the manipulation, the 95th percentile of the object's deviation from the recording is within
       ``follow_pos_mm`` and ``follow_rot_deg``;
    2. at the last recorded frame the object is within ``final_pos_mm`` of where the demonstration leaves it;
    3. it never drops: no frame of the manipulation or after has a deviation over ``drop_pos_mm`` while no part
       of the hand touches it (the first such frame is the drop frame).

    An episode whose object never moves (nothing was manipulated) succeeds on 2 and 3 alone: the hand must
    not have knocked it away. ``recorded_moved_mm`` (n,): the recorded object's distance from its first valid
    pose; NaN where not valid.
    """
    n = len(pos_dev_mm)
    moved = np.nan_to_num(recorded_moved_mm, nan=0.0) > params.moved_mm
    manipulation = np.zeros(n, dtype=bool)
    if moved.any():
        idx = np.flatnonzero(moved)
        manipulation[idx[0] : idx[-1] + 1] = True
    after = np.zeros(n, dtype=bool)
    if manipulation.any():
        after[np.flatnonzero(manipulation)[0] :] = True
    else:
        after[:] = True
    dropped = after & (np.nan_to_num(pos_dev_mm, nan=0.0) > params.drop_pos_mm) & ~sim_contact
    drop_frame = int(np.flatnonzero(dropped)[0]) if dropped.any() else None
    reasons = []
    follow_pos = pos_dev_mm[manipulation & np.isfinite(pos_dev_mm)]
    follow_rot = rot_dev_deg[manipulation & np.isfinite(rot_dev_deg)]
    if len(follow_pos) and np.percentile(follow_pos, 95) > params.follow_pos_mm:
        reasons.append(
            f"object deviates {np.percentile(follow_pos, 95):.0f} mm (95th percentile) from the recording while "
            f"manipulated (tolerance {params.follow_pos_mm:.0f} mm)"
        )
    if len(follow_rot) and np.percentile(follow_rot, 95) > params.follow_rot_deg:
        reasons.append(
            f"object turns {np.percentile(follow_rot, 95):.0f} deg (95th percentile) away from the recording while "
            f"manipulated (tolerance {params.follow_rot_deg:.0f} deg)"
        )
    finite = np.flatnonzero(np.isfinite(pos_dev_mm))
    if not len(finite):
        reasons.append("no frame with a valid recorded object pose to compare with")
    elif pos_dev_mm[finite[-1]] > params.final_pos_mm:
        reasons.append(
            f"object ends {pos_dev_mm[finite[-1]]:.0f} mm from where the demonstration leaves it "
            f"(tolerance {params.final_pos_mm:.0f} mm)"
        )
    if drop_frame is not None:
        reasons.append(f"object dropped at frame {drop_frame}")
    return Verdict(not reasons, "; ".join(reasons), drop_frame, manipulation)
