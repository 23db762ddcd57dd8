"""Conventions a DF-2 file does not state, as explicit settings, and the probe that picks the extrinsics one.

- Extrinsics direction: a stored camera 4x4 either maps camera coordinates to the world (``T_world_cam``)
  or the world to the camera (``T_cam_world``). :func:`probe_extrinsics` projects the wrists and objects
  into every camera under both readings and picks the one under which they land in front of the cameras
  and inside the images for most frames. That test is weak where every camera looks at the workspace from
  about the distance ``RGBD_0`` does (the wrong reading then maps the workspace onto itself), so a second,
  rig-level cue breaks ties: cameras on mounts have no roll, so under the right reading their x axes share
  one horizontal plane (a common "up" is perpendicular to all of them).
- Depth unit of ``aligned_depth`` (uint16): millimetres by the vendor toolkit's convention.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..geometry import invert_transform, project_points

ExtrinsicsConvention = Literal["T_world_cam", "T_cam_world"]
EXTRINSICS_CONVENTIONS: tuple[ExtrinsicsConvention, ...] = ("T_world_cam", "T_cam_world")

DepthUnit = Literal["mm", "m", "0.1mm"]
DEPTH_UNIT_TO_METRES: dict[str, float] = {"mm": 1e-3, "m": 1.0, "0.1mm": 1e-4}


def extrinsics_to_T_world_cam(extrinsics: np.ndarray, convention: ExtrinsicsConvention) -> np.ndarray:
    """The stored 4x4 read under ``convention``, returned as ``T_world_cam``."""
    if convention == "T_world_cam":
        return np.asarray(extrinsics, dtype=np.float64)
    if convention == "T_cam_world":
        return invert_transform(extrinsics)
    raise ValueError(f"unknown extrinsics convention {convention!r}; expected one of {EXTRINSICS_CONVENTIONS}")


@dataclass(frozen=True)
class ProbeCamera:
    """The calibration of one camera as the probe needs it."""

    name: str
    extrinsics: np.ndarray  # the stored 4x4
    K: np.ndarray
    dist: np.ndarray
    width: int
    height: int


@dataclass(frozen=True)
class ExtrinsicsProbe:
    """Which direction the probe chose and how clearly.

    ``scores``: per convention, the fraction of (camera, point, frame) samples that project in front of
    the camera and inside its image. ``clarity``: (best - other) / best, 0 when undecided.
    ``per_camera``: per convention, the score of each camera.
    """

    chosen: ExtrinsicsConvention
    scores: dict[ExtrinsicsConvention, float]
    clarity: float
    samples: int
    per_camera: dict[ExtrinsicsConvention, dict[str, float]]
    #: Per convention, RMS (over cameras) of the camera x axes' component along the best common "up";
    #: ~0 for an upright rig. ``None`` with fewer than 3 cameras.
    horizon_rms: dict[ExtrinsicsConvention, float] | None = None
    #: "in_view" or "horizon": which cue decided.
    decided_by: str = "in_view"

    @property
    def decisive(self) -> bool:
        return self.clarity >= 0.2 and self.samples > 0

    def describe(self) -> str:
        a, b = EXTRINSICS_CONVENTIONS
        verdict = f"clear, by {self.decided_by}" if self.decisive else "UNCLEAR - check the overlays and set it by hand"
        text = (
            f"{self.chosen} ({verdict}: {self.scores[a]:.0%} of samples in view as {a}, "
            f"{self.scores[b]:.0%} as {b}; {self.samples} samples"
        )
        if self.horizon_rms is not None:
            text += f"; camera roll rms {self.horizon_rms[a]:.2f} as {a}, {self.horizon_rms[b]:.2f} as {b}"
        return text + ")"


def horizon_rms(x_axes: np.ndarray) -> float:
    """How far (N, 3) unit camera x axes are from sharing one plane: sqrt of the smallest eigenvalue of their
    mean outer product (0 when a common "up" is perpendicular to all of them)."""
    x = np.asarray(x_axes, dtype=np.float64).reshape(-1, 3)
    return float(np.sqrt(max(np.linalg.eigvalsh(x.T @ x / len(x))[0], 0.0)))


def probe_extrinsics(
    cameras: Sequence[ProbeCamera],
    points_world: np.ndarray,
    *,
    default: ExtrinsicsConvention = "T_world_cam",
) -> ExtrinsicsProbe:
    """Pick the extrinsics direction under which ``points_world`` (M, 3) land inside the images.

    ``points_world`` are tracked points (wrists, objects) over a sample of frames; non-finite rows are
    dropped. Cameras whose stored extrinsics are the identity (the world's origin camera) say nothing and
    are still scored, equally under both readings.
    """
    pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    per_camera: dict[ExtrinsicsConvention, dict[str, float]] = {c: {} for c in EXTRINSICS_CONVENTIONS}
    x_axes: dict[ExtrinsicsConvention, list[np.ndarray]] = {c: [] for c in EXTRINSICS_CONVENTIONS}
    hits = dict.fromkeys(EXTRINSICS_CONVENTIONS, 0)
    total = 0
    for cam in cameras:
        total += len(pts)
        for convention in EXTRINSICS_CONVENTIONS:
            if len(pts) == 0:
                x_axes[convention].append(extrinsics_to_T_world_cam(cam.extrinsics, convention)[:3, 0])
                per_camera[convention][cam.name] = 0.0
                continue
            T_world_cam = extrinsics_to_T_world_cam(cam.extrinsics, convention)
            x_axes[convention].append(T_world_cam[:3, 0])
            uv, depth = project_points(pts, T_world_cam=T_world_cam, K=cam.K, dist=cam.dist)
            inside = (
                (depth > 0.05) & (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height)
            )
            hits[convention] += int(inside.sum())
            per_camera[convention][cam.name] = float(inside.mean())
    scores = {c: (hits[c] / total if total else 0.0) for c in EXTRINSICS_CONVENTIONS}
    a, b = EXTRINSICS_CONVENTIONS
    horizon = {c: horizon_rms(np.array(x_axes[c])) for c in EXTRINSICS_CONVENTIONS} if len(cameras) >= 3 else None
    decided_by = "in_view"
    if scores[a] == scores[b]:
        chosen, clarity = default, 0.0
    else:
        chosen = a if scores[a] > scores[b] else b
        other = b if chosen == a else a
        clarity = (scores[chosen] - scores[other]) / scores[chosen]
    if clarity < 0.2 and horizon is not None and max(horizon.values()) > 0.05:
        # The in-view cue cannot tell: let the upright-rig cue decide, as clearly as it separates the two.
        best = a if horizon[a] < horizon[b] else b
        other = b if best == a else a
        horizon_clarity = (horizon[other] - horizon[best]) / horizon[other]
        if scores[best] >= scores[other] - 0.1 and horizon_clarity > clarity:
            chosen, clarity, decided_by = best, horizon_clarity, "horizon"
    return ExtrinsicsProbe(chosen=chosen, scores=scores, clarity=clarity, samples=total, per_camera=per_camera,
                           horizon_rms=horizon, decided_by=decided_by)
