"""The review workstation: :func:`start_studio` serves a folder of episodes in the browser.

:class:`Studio` holds the state and actions with no GUI in it; :class:`Workstation` is its GUI on a viser
server (the panels in :mod:`.panels`, what they do in :mod:`.workstation`); :class:`EpisodeScene` is the 3D
scene and :class:`RobotView` the robot in it.
"""

from __future__ import annotations

from .marks import MARK_KINDS, TimelineMarks, frame_runs
from .offered import Choice
from .origin import allow_origins, normalise_origin, served_origins, serving_with_origins
from .player import Player
from .renderer import LatestWorker
from .robot_view import RobotView
from .scene import EpisodeScene, SceneLayers, frustum_fov_aspect
from .server import RunningStudio, is_loopback, start_studio
from .studio import FrameView, LoadedEpisode, PlotSeries, Studio, StudioEvent
from .text import md_block, md_code, md_text, shorten
from .workstation import Workstation

__all__ = [
    "MARK_KINDS",
    "Choice",
    "EpisodeScene",
    "FrameView",
    "LatestWorker",
    "LoadedEpisode",
    "Player",
    "PlotSeries",
    "RobotView",
    "RunningStudio",
    "SceneLayers",
    "Studio",
    "StudioEvent",
    "TimelineMarks",
    "Workstation",
    "allow_origins",
    "frame_runs",
    "frustum_fov_aspect",
    "is_loopback",
    "md_block",
    "md_code",
    "md_text",
    "normalise_origin",
    "served_origins",
    "serving_with_origins",
    "shorten",
    "start_studio",
]
