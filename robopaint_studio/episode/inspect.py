"""A readable summary of an episode and the anomalies found in its data (``robopaint-studio inspect``).

Per-frame data is scanned in blocks so memory stays bounded whatever the episode's size.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Required, TypedDict

import numpy as np

from ..video.errors import VideoError
from .errors import Anomaly, EpisodeError
from .pad_faults import STUCK_RUN_S, SaturationScan, mark_repeats, stuck_frames
from .reader import Episode
from .tracks import Hand

BLOCK = 256


@dataclass
class CameraSummary:
    name: str
    kind: str
    codec: str
    container: str
    width: int
    height: int
    frames: int
    clock_frames: int
    offset_ms: float
    max_residual_ms: float
    fps: float
    relative_to: str


class HandSummary(TypedDict, total=False):
    """One hand of a :class:`Report`: its model, joint count and (with tactile) its pads and peak forces."""

    description: Required[str]
    joints: Required[int]
    #: Pad name -> its taxel count, or ``"total only"`` for a pad without per-taxel values.
    pads: dict[str, int | str]
    #: Pad name -> the largest total force over the episode.
    peak_force: dict[str, float]


class ObjectSummary(TypedDict):
    """One object track of a :class:`Report`: how many frames hold a valid pose."""

    name: str
    id: str
    valid_frames: int


@dataclass
class Report:
    """Everything ``inspect`` prints, as data (tests and the GUI use it too)."""

    path: str
    frames: int
    duration_s: float
    fps: float
    hands: dict[str, HandSummary] = field(default_factory=dict)
    objects: list[ObjectSummary] = field(default_factory=list)
    cameras: list[CameraSummary] = field(default_factory=list)
    conventions: dict[str, str] = field(default_factory=dict)
    instruction: str = ""
    meta: dict[str, str] = field(default_factory=dict)
    anomalies: list[Anomaly] = field(default_factory=list)


def _frame_ranges(frames: np.ndarray) -> str:
    """``[3,4,5,9]`` -> ``"3-5, 9"`` (at most 6 ranges shown)."""
    if frames.size == 0:
        return ""
    breaks = np.flatnonzero(np.diff(frames) != 1)
    starts = np.r_[frames[0], frames[breaks + 1]]
    ends = np.r_[frames[breaks], frames[-1]]
    parts = [f"{a}" if a == b else f"{a}-{b}" for a, b in zip(starts, ends, strict=True)]
    return ", ".join(parts[:6]) + (f", ... ({len(parts)} runs)" if len(parts) > 6 else "")


def hand_input_anomalies(hand: Hand) -> list[Anomaly]:
    """Frames of ``hand`` whose wrist pose or joints cannot be used: NaN, or a quaternion of zero length
    (kinds ``nan_pose`` and ``nan_joints``, with the frames)."""
    anomalies = []
    for kind, path, read, what in (
        ("nan_pose", hand.paths.handpose, hand.handpose, "wrist pose"),
        ("nan_joints", hand.paths.joints, hand.joints, "joints"),
    ):
        if path is None:
            continue
        rows = read()
        broken = ~np.isfinite(rows).all(axis=1)
        if kind == "nan_pose":  # [x, y, z, qw, qx, qy, qz]: a zero-length quaternion is no rotation at all
            broken |= np.linalg.norm(np.nan_to_num(rows[:, 3:7]), axis=1) < 1e-6
            what = "wrist pose (NaN, or a quaternion of zero length)"
        bad = np.flatnonzero(broken)
        if bad.size:
            anomalies.append(Anomaly(kind, path, f"{bad.size} frames with non-finite {what}: {_frame_ranges(bad)}",
                                     tuple(int(x) for x in bad)))
    return anomalies


def _scan_hand(episode: Episode, side: str, anomalies: list[Anomaly]) -> HandSummary:
    hand = episode.hands[side]
    info: HandSummary = {"description": hand.description, "joints": len(hand.joint_names)}
    n = episode.n_frames
    anomalies += hand_input_anomalies(hand)
    layout = hand.tactile_layout
    if layout is not None:
        info["pads"] = {p.name: p.taxels if p.taxels is not None else "total only" for p in layout.pads}
        lo = np.full(layout.width, np.inf, np.float32)
        hi = np.full(layout.width, -np.inf, np.float32)
        peak = dict.fromkeys(layout.names, 0.0)
        broken: list[np.ndarray] = []
        repeats = np.zeros((len(layout.pads), n), bool)  # pad p's values at frame t are exactly those at t - 1
        previous: np.ndarray | None = None
        saturation = SaturationScan(layout.width, episode.fps)
        for start in range(0, n, BLOCK):
            rows = hand.tactile_rows(slice(start, min(n, start + BLOCK)))
            mark_repeats(rows, previous, layout, repeats, start)
            saturation.add(rows)
            previous = rows[-1]
            broken.append(start + np.flatnonzero(~np.isfinite(rows).all(axis=1)))
            lo = np.minimum(lo, np.nanmin(rows, axis=0))
            hi = np.maximum(hi, np.nanmax(rows, axis=0))
            for pad, frames in hand.tactile(slice(start, min(n, start + BLOCK))).items():
                peak[pad] = max(peak[pad], float(np.nanmax(frames.total)))
        info["peak_force"] = peak
        bad = np.concatenate(broken) if broken else np.zeros(0, int)
        if bad.size:
            anomalies.append(Anomaly("nan_tactile", str(hand.paths.tactile),
                                     f"{bad.size} frames with non-finite tactile values: {_frame_ranges(bad)}",
                                     tuple(int(x) for x in bad)))  # fmt: skip
        if n > 1:
            for p, pad_layout in enumerate(layout.pads):
                cols = slice(pad_layout.offset, pad_layout.offset + pad_layout.width)
                span = hi[cols] - lo[cols]
                if np.all(span == 0):
                    value = float(lo[cols].mean())
                    anomalies.append(Anomaly("stuck_pad", f"{hand.paths.tactile}:{pad_layout.name}",
                                             f"{side} pad {pad_layout.name} never changes over {n} frames "
                                             f"(mean value {value:.3g}): sensor stuck or disconnected"))
                    continue
                stuck = stuck_frames(repeats[p], round(STUCK_RUN_S * episode.fps))
                if stuck.size:
                    anomalies.append(Anomaly("stuck_pad", f"{hand.paths.tactile}:{pad_layout.name}",
                                             f"{side} pad {pad_layout.name} repeats the same values in {stuck.size} "
                                             f"frames: {_frame_ranges(stuck)} (sensor stuck there)",
                                             tuple(int(x) for x in stuck)))  # fmt: skip
            for pad_layout, clipped in saturation.frames(layout, lo, repeats).items():
                anomalies.append(Anomaly("saturated_pad", f"{hand.paths.tactile}:{pad_layout.name}",
                                         f"{side} pad {pad_layout.name} holds its highest reading in {clipped.size} "
                                         f"frames: {_frame_ranges(clipped)} (sensor saturated there)",
                                         tuple(int(x) for x in clipped)))  # fmt: skip
    return info


def inspect_episode(episode: Episode, *, check_video: bool = True) -> Report:
    """Summarise ``episode`` and scan it for anomalies (NaN poses, invalid object frames, stuck, dead or saturated
    pads (:mod:`.pad_faults`), unreadable video payloads, clocks)."""
    anomalies = list(episode.anomalies)
    report = Report(path=str(episode.path), frames=episode.n_frames, duration_s=episode.duration_s, fps=episode.fps,
                    instruction=episode.instruction, meta=dict(episode.meta), anomalies=anomalies)
    for side in episode.hands:
        try:
            report.hands[side] = _scan_hand(episode, side, anomalies)
        except EpisodeError as exc:
            anomalies.append(Anomaly("unreadable", exc.h5path, str(exc)))
    for obj in episode.objects:
        try:
            valid = obj.valid()
        except EpisodeError as exc:
            anomalies.append(Anomaly("unreadable", obj.path, str(exc)))
            continue
        invalid = np.flatnonzero(~valid)
        report.objects.append({"name": obj.name, "id": obj.object_id, "valid_frames": int(valid.sum())})
        if invalid.size:
            anomalies.append(Anomaly("invalid_object", obj.path,
                                     f"object {obj.name!r} invalid in {invalid.size} frames: {_frame_ranges(invalid)}",
                                     tuple(int(x) for x in invalid)))
    for cam in episode.cameras:
        codec = container = "?"
        frames = 0
        if check_video and cam.has_video:
            try:
                video = cam.video()
                video.ensure_index()
                codec, container, frames = video.codec, video.container, video.num_frames
            except VideoError as exc:
                anomalies.append(Anomaly("video", cam.paths.data or cam.name, f"{cam.name}: {exc}"))
        offset = residual = 0.0
        clock_frames = 0
        fps = 0.0
        try:
            ts = cam.timestamps_us
            clock_frames = int(ts.size)
            if ts.size > 1:
                fps = (ts.size - 1) / ((ts[-1] - ts[0]) * 1e-6)
            alignment = cam.alignment()
            offset = alignment.offset_us / 1000.0
            residual = alignment.max_abs_residual_us / 1000.0
            if frames and clock_frames != frames:
                anomalies.append(Anomaly("clock", cam.paths.timestamp or cam.name,
                                         f"{cam.name}: {clock_frames} timestamps but {frames} video frames"))
        except (EpisodeError, ValueError) as exc:
            anomalies.append(Anomaly("clock", cam.paths.timestamp or cam.name, f"{cam.name}: {exc}"))
        report.cameras.append(CameraSummary(cam.name, cam.kind, codec, container, cam.width, cam.height, frames,
                                            clock_frames, offset, residual, fps, cam.relative_to))
    probe = episode.extrinsics_probe
    report.conventions = {
        "extrinsics": probe.describe() if probe is not None else f"{episode.extrinsics_convention} (set by hand)",
        "depth_unit": episode.depth_unit,
        "quaternion": "wxyz (stored [x, y, z, qw, qx, qy, qz])",
    }
    return report


#: anomaly kinds that mean the export would write wrong data: a stream the reader had to ignore or could not
#: lay out (its values would be zeros or another hand's), joint columns without their names, a clock that goes
#: back or repeats, camera calibration that cannot be used, an unreadable part. NaN frames are checked on the
#: values the export writes (``export.finite``); stuck pads, invalid object frames and the like are warnings.
EXPORT_BLOCKING_KINDS = frozenset({"shape", "names", "tactile", "clock", "calibration", "unreadable"})


#: anomaly kinds of frames the export refuses unless told to drop them (``--skip-bad-frames``)
BAD_FRAME_KINDS = frozenset({"nan_pose", "nan_joints", "nan_tactile"})


def blocks_export(anomaly: Anomaly) -> bool:
    """Whether ``anomaly`` keeps an episode out of an export (unless the user accepts it)."""
    return anomaly.kind in EXPORT_BLOCKING_KINDS


def episode_anomalies(episode: Episode, *, check_video: bool = False) -> list[Anomaly]:
    """The anomalies of ``episode``: the one list ``inspect``, the episode browser, the workstation's anomaly
    list and timeline and the export all show (``check_video``: also index every video payload, which reads
    all of them; without it a corrupt video shows once the episode is opened and its videos are indexed)."""
    return inspect_episode(episode, check_video=check_video).anomalies


def format_report(report: Report) -> str:
    """The report as text for a terminal."""
    lines = [
        f"Episode   {report.path}",
        f"Frames    {report.frames} over {report.duration_s:.2f} s ({report.fps:.2f} Hz reference clock)",
    ]
    if report.instruction:
        lines.append(f"Task      {report.instruction}")
    if report.meta:
        lines.append("Meta      " + "; ".join(f"{k}={v}" for k, v in sorted(report.meta.items())))
    for side, info in report.hands.items():
        pads = info.get("pads", {})
        lines.append(f"Hand      {side}: {info['description'] or '?'}, {info['joints']} joints, {len(pads)} pads")
        if pads:
            peak = info.get("peak_force", {})
            lines.append("          pads " + ", ".join(f"{p}({t}, peak {peak.get(p, 0):.1f})" for p, t in pads.items()))
    for obj in report.objects:
        lines.append(f"Object    {obj['name']} (id {obj['id']}): valid in {obj['valid_frames']}/{report.frames} frames")
    lines.append("Cameras")
    lines.append(f"  {'name':<16}{'codec':<7}{'container':<10}{'size':<11}{'frames':>7}{'clock':>7}{'Hz':>7}"
                 f"{'offset ms':>11}{'max res ms':>11}")
    for c in report.cameras:
        lines.append(f"  {c.name:<16}{c.codec:<7}{c.container:<10}{f'{c.width}x{c.height}':<11}{c.frames:>7}"
                     f"{c.clock_frames:>7}{c.fps:>7.1f}{c.offset_ms:>11.1f}{c.max_residual_ms:>11.1f}")
    lines.append("Conventions")
    for key, value in report.conventions.items():
        lines.append(f"  {key:<11} {value}")
    lines.append(f"Anomalies ({len(report.anomalies)})" if report.anomalies else "Anomalies none")
    lines.extend(f"  {a}" for a in report.anomalies)
    return "\n".join(lines)
