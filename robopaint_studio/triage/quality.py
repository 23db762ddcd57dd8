"""Per-frame quality flags of one episode: where a reviewer should look, as (first frame, kind, detail, last frame).

Sources, each with its documented threshold:

- the recorded tracks, read in blocks of :data:`BLOCK` frames: **wrist jumps** (``wrist_jump``: the glove wrist
  moving faster than :data:`WRIST_JUMP_SPEED_M_S` or turning faster than :data:`WRIST_JUMP_DEG_S` between two
  frames, a tracking glitch rather than a hand) and **object jumps** (``object_jump``, :data:`OBJECT_JUMP_SPEED_M_S`
  / :data:`OBJECT_JUMP_DEG_S`, between consecutive valid poses);
- the reference clock: **clock gaps** (``clock_gap``: an interval over :data:`CLOCK_GAP_FACTOR` times the median,
  frames were dropped there);
- the anomalies ``inspect`` lists (:func:`~robopaint_studio.episode.inspect.episode_anomalies`, the one source of
  truth): every anomaly with frames (NaN poses / joints / tactile, invalid object frames, pads stuck or saturated
  over a run: :mod:`robopaint_studio.episode.pad_faults`)
  becomes flags of its own kind, and a pad stuck over the whole episode (``stuck_pad``, dead or disconnected)
  a flag over every frame;
- the arm replay: **unreachable** frames (``unreachable``: the arm's IK misses the wrist by more than its
  tolerances, :class:`~robopaint_studio.render.arm_ik.ArmIKParams`);
- the physics check: **penetration spikes** (``penetration``: hand-object penetration deeper than
  :data:`PENETRATION_SPIKE_MM`) and the **simulated drop** (``drop``: the frame the object fell away).

Consecutive flagged frames of one kind are one flag (its first and last frame), so "next flagged frame" steps
from event to event; at most :data:`MAX_FLAGS` are kept (the earliest).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..episode import Anomaly, Episode
from ..physics import PENETRATION_SPIKE_MM
from ..review import CheckFlag

__all__ = [
    "BLOCK",
    "CLOCK_GAP_FACTOR",
    "MAX_FLAGS",
    "OBJECT_JUMP_DEG_S",
    "OBJECT_JUMP_SPEED_M_S",
    "PENETRATION_SPIKE_MM",
    "WRIST_JUMP_DEG_S",
    "WRIST_JUMP_SPEED_M_S",
    "anomaly_flags",
    "clock_gap_flags",
    "mask_flags",
    "pose_jump_flags",
    "quality_flags",
]

#: frames read at a time from a track
BLOCK = 512
#: a glove wrist faster than this (m/s) or turning faster than this (deg/s) between two frames jumped: a human
#: wrist peaks near 2 m/s and 1000 deg/s in quick manipulation
WRIST_JUMP_SPEED_M_S = 3.0
WRIST_JUMP_DEG_S = 1500.0
#: the same for a tracked object (between consecutive valid poses)
OBJECT_JUMP_SPEED_M_S = 3.0
OBJECT_JUMP_DEG_S = 1500.0
#: a reference-clock interval over this many times the median is a gap (at least one frame missing)
CLOCK_GAP_FACTOR = 1.5
#: most flags kept per episode
MAX_FLAGS = 2_000
#: anomaly kinds whose whole-episode form (no frames) still marks frames: a pad that never changes
WHOLE_EPISODE_KINDS = frozenset({"stuck_pad"})


def mask_flags(mask: np.ndarray, kind: str, detail: str | None = None, *, values: np.ndarray | None = None,
               unit: str = "") -> list[CheckFlag]:  # fmt: skip
    """One flag per run of True in ``mask`` (n,): ``detail``, else the run's largest ``values`` in ``unit``."""
    padded = np.r_[False, np.asarray(mask, bool), False].astype(np.int8)
    starts = np.flatnonzero(np.diff(padded) == 1)
    ends = np.flatnonzero(np.diff(padded) == -1) - 1
    flags = []
    for a, b in zip(starts, ends, strict=True):
        text = detail
        if text is None and values is not None:
            text = f"up to {float(np.nanmax(values[a : b + 1])):.1f} {unit}".rstrip()
        flags.append(CheckFlag(int(a), kind, text or kind, int(b)))
    return flags


def _angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Rotation angle (deg) from each ``R_a`` to ``R_b`` (k, 3, 3)."""
    cos = (np.einsum("kij,kij->k", R_a, R_b) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def pose_jump_flags(
    read: Callable[[slice], np.ndarray], n: int, t_s: np.ndarray, *, kind: str, what: str, speed_m_s: float,
    deg_s: float, read_valid: Callable[[slice], np.ndarray] | None = None,
) -> list[CheckFlag]:  # fmt: skip
    """Flags where a pose track (``read(slice) -> (k, 4, 4)``, metres, world; ``read_valid(slice) -> (k,)``) moves
    faster than ``speed_m_s`` or turns faster than ``deg_s`` between consecutive usable frames (clock ``t_s``)."""
    jumped = np.zeros(n, bool)
    step_m = np.zeros(n)
    last_T: np.ndarray | None = None
    last_t = 0.0
    for start in range(0, n, BLOCK):
        frames = slice(start, min(n, start + BLOCK))
        T = np.asarray(read(frames), dtype=np.float64)
        ok = np.isfinite(T).all(axis=(1, 2))
        if read_valid is not None:
            ok &= np.asarray(read_valid(frames), bool)
        for i in np.flatnonzero(ok):  # consecutive usable frames, across blocks
            if last_T is not None:
                dt = max(t_s[start + i] - last_t, 1e-6)
                d = float(np.linalg.norm(T[i, :3, 3] - last_T[:3, 3]))
                a = float(_angle_deg(last_T[None, :3, :3], T[i : i + 1, :3, :3])[0])
                if d / dt > speed_m_s or a / dt > deg_s:
                    jumped[start + i] = True
                    step_m[start + i] = d
            last_T, last_t = T[i], float(t_s[start + i])
    flags = mask_flags(jumped, kind, values=step_m * 1000.0, unit="mm in one frame")
    return [f._replace(detail=f"{what}: {f.detail}") for f in flags]


def clock_gap_flags(timestamps_us: np.ndarray) -> list[CheckFlag]:
    """A flag at the frame after each gap of the reference clock (:data:`CLOCK_GAP_FACTOR`)."""
    t = np.asarray(timestamps_us, dtype=np.float64)
    if len(t) < 3:
        return []
    dt = np.diff(t)
    median = float(np.median(dt))
    if median <= 0:
        return []
    flags = []
    for i in np.flatnonzero(dt > CLOCK_GAP_FACTOR * median):
        flags.append(CheckFlag(int(i + 1), "clock_gap", f"{dt[i] / 1000:.1f} ms since the frame before (median "
                                                         f"{median / 1000:.1f} ms)", int(i + 1)))  # fmt: skip
    return flags


def anomaly_flags(anomalies: Sequence[Anomaly], n: int) -> list[CheckFlag]:
    """The anomalies ``inspect`` lists, as flags: one per run of their frames; a whole-episode stuck pad over
    every frame."""
    flags: list[CheckFlag] = []
    for anomaly in anomalies:
        detail = f"{anomaly.where}: {anomaly.message}"
        if anomaly.frames:
            mask = np.zeros(n, bool)
            frames = np.asarray([f for f in anomaly.frames if 0 <= f < n], dtype=np.int64)
            mask[frames] = True
            flags += mask_flags(mask, anomaly.kind, detail)
        elif anomaly.kind in WHOLE_EPISODE_KINDS and n > 0:
            flags.append(CheckFlag(0, anomaly.kind, detail, n - 1))
    return flags


def quality_flags(
    episode: Episode,
    *,
    anomalies: Sequence[Anomaly],
    arm_reachable: np.ndarray | None = None,
    arm_pos_err_m: np.ndarray | None = None,
    penetration_mm: np.ndarray | None = None,
    drop_frame: int | None = None,
    drop_reason: str = "",
) -> list[CheckFlag]:
    """Every quality flag of ``episode`` (see the module docstring), sorted by frame, at most :data:`MAX_FLAGS`.
    ``arm_reachable`` / ``arm_pos_err_m`` (n,): the arm replay; ``penetration_mm`` (n,), ``drop_frame``: the
    physics check (None where not run)."""
    n = episode.n_frames
    t_s = np.asarray(episode.timestamps_us, dtype=np.float64) * 1e-6
    flags = anomaly_flags(anomalies, n) + clock_gap_flags(episode.timestamps_us)
    for side, hand in episode.hands.items():
        if hand.paths.handpose is not None:
            flags += pose_jump_flags(hand.T_world_wrist, n, t_s, kind="wrist_jump", what=f"{side} wrist",
                                     speed_m_s=WRIST_JUMP_SPEED_M_S, deg_s=WRIST_JUMP_DEG_S)  # fmt: skip
    for obj in episode.objects:
        flags += pose_jump_flags(obj.T_world_obj, n, t_s, kind="object_jump", what=f"object {obj.name!r}",
                                 speed_m_s=OBJECT_JUMP_SPEED_M_S, deg_s=OBJECT_JUMP_DEG_S,
                                 read_valid=obj.valid)  # fmt: skip
    if arm_reachable is not None:
        err = None if arm_pos_err_m is None else np.asarray(arm_pos_err_m) * 1000.0
        found = mask_flags(~np.asarray(arm_reachable, bool), "unreachable", values=err, unit="mm wrist error")
        flags += [f._replace(detail=f"arm out of reach: {f.detail}") for f in found]
    if penetration_mm is not None:
        depth = np.nan_to_num(np.asarray(penetration_mm, dtype=np.float64))
        flags += mask_flags(depth >= PENETRATION_SPIKE_MM, "penetration", values=depth, unit="mm deep")
    if drop_frame is not None and 0 <= drop_frame < max(n, 1):
        flags.append(CheckFlag(int(drop_frame), "drop", drop_reason or "the simulated object fell away",
                               int(drop_frame)))  # fmt: skip
    flags.sort(key=lambda f: (f.frame, f.end_frame, f.kind))
    return flags[:MAX_FLAGS]
