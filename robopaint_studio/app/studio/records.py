"""What the studio hands out: the open episode (:class:`LoadedEpisode`), one rendered frame (:class:`FrameView`),
the plots' series (:class:`PlotSeries`), how extrinsics are read (:class:`ExtrinsicsState`) and the events
listeners subscribe to (:data:`StudioEvent`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np

from ...episode.errors import Anomaly
from ...episode.reader import Episode
from ...overlay.frame_geometry import FrameGeometry
from ...overlay.overlay_models import OverlayModels
from ...retarget import (
    FrameSolution,
    RetargetSession,
)
from ...review.sidecar import EpisodeSidecar

__all__ = ["ExtrinsicsState", "FrameView", "LoadedEpisode", "PlotSeries", "StudioEvent"]


StudioEvent = Literal[
    "catalog",  # the folder listing changed: payload None
    "episode",  # an episode was opened: payload LoadedEpisode
    "solve_progress",  # background episode solve: payload (done, total)
    "solved",  # background episode solve finished: payload SolveHandle
    "series",  # per-frame plot series ready: payload PlotSeries
    "review",  # the open episode's review changed: payload EpisodeReview
    "cameras",  # camera poses or the view set changed: payload None
    "robot",  # the robot replay (arm IK over the episode) is ready: payload RobotPlayback
    "occlusion",  # how much the arm hides the hand and objects in the shown views: payload OcclusionReport
    "params",  # the retargeting parameters changed (an edit, a preset): payload RetargetParams
    "physics_progress",  # a physics check is under way: payload PhysicsJob (its stage and progress)
    "physics",  # a physics check finished, failed or was cancelled: payload PhysicsJob
]


@dataclass
class LoadedEpisode:
    """Everything opened for one episode: the reader, the retargeting session, the overlay models, the
    sidecar of camera edits; ``relative`` is its path in the served folder (the review store's key)."""

    relative: str
    path: Path
    episode: Episode
    session: RetargetSession
    models: OverlayModels
    sidecar: EpisodeSidecar
    objects: tuple[str, ...]
    preset: str
    seconds: float
    #: the episode's anomalies (:func:`~robopaint_studio.episode.inspect.episode_anomalies`: inspect's list)
    anomalies: tuple[Anomaly, ...] = ()
    #: ``T_world_table`` estimated from the objects, on first use
    table: np.ndarray | None = None
    #: the default robot base, chosen once (for the views shown then) so tuning never moves the robot
    default_base: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        return self.episode.n_frames

    def close(self) -> None:
        self.episode.close()


@dataclass
class FrameView:
    """One rendered frame: the world geometry, the solution shown, the camera images (name -> (h, w, 3)
    uint8) and a timing breakdown in seconds (``geometry``, ``solve``, ``images``)."""

    frame: int
    geometry: FrameGeometry
    solution: dict[str, FrameSolution]
    images: dict[str, np.ndarray]
    seconds: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class PlotSeries:
    """Per-frame series of a solved episode for the plots: ``time_s`` (n,), per side ``tip_error_mm`` (n,)
    mean fingertip position error, ``contact_error_mm`` (n,) (NaN without contact), and the glove's per-pad
    total force ``pad_force`` {pad: (n,)} in the tactile unit of the file (N for the sample)."""

    params_hash: str
    time_s: np.ndarray
    tip_error_mm: dict[str, np.ndarray]
    contact_error_mm: dict[str, np.ndarray]
    pad_force: dict[str, dict[str, np.ndarray]]


class ExtrinsicsState(NamedTuple):
    """How an episode's camera extrinsics are read: ``convention``; ``source`` "sidecar" (chosen by a person),
    "probe" (the reader's probe) or "fixed"; ``detail`` for people (the probe's verdict); ``doubtful``: the
    probe could not tell, so the overlays may be far off until a person chooses."""

    convention: str
    source: Literal["sidecar", "probe", "fixed"]
    detail: str
    doubtful: bool = False
