"""The workstation's GUI panels: each ``build_*`` adds its controls to a viser GUI and returns their handles
(viser style); the controls' callbacks only call the panel's actions (its ``*Actions`` protocol, which the
:class:`~robopaint_studio.app.workstation.Workstation` satisfies), and the ``fill_*`` functions show the
data they are given: a panel never reaches into the studio."""

from __future__ import annotations

from .cameras import CameraHandles, CamerasActions, build_cameras
from .episodes import EpisodeHandles, EpisodesActions, build_episodes
from .physics import PhysicsActions, PhysicsHandles, build_physics, build_physics_plot
from .review import ReviewActions, ReviewHandles, build_review
from .robot import RobotActions, RobotHandles, build_robot
from .timeline import TimelineActions, TimelineHandles, build_timeline
from .tuning import TuningActions, TuningHandles, build_tuning

__all__ = [
    "CameraHandles",
    "CamerasActions",
    "EpisodeHandles",
    "EpisodesActions",
    "PhysicsActions",
    "PhysicsHandles",
    "ReviewActions",
    "ReviewHandles",
    "RobotActions",
    "RobotHandles",
    "TimelineActions",
    "TimelineHandles",
    "TuningActions",
    "TuningHandles",
    "build_cameras",
    "build_episodes",
    "build_physics",
    "build_physics_plot",
    "build_review",
    "build_robot",
    "build_timeline",
    "build_tuning",
]
