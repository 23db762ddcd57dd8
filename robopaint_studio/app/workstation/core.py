"""What every part of the workstation shares: its server, studio, scene and panel handles, and the plumbing
that keeps a callback's error from reaching viser (reported to the user instead).

The :class:`~robopaint_studio.app.workstation.Workstation` is built from one class per concept (timeline,
frame rendering, cameras, robot, tuning, episodes, review, export), each deriving from
:class:`WorkstationCore`, so that each concept's module can be read alone.
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable
from typing import Any, TypeVar

import viser

from ...review.state import ReadOnlyError
from ..offered import Choice
from ..panels.cameras import CameraHandles
from ..panels.episodes import EpisodeHandles
from ..panels.physics import PhysicsHandles
from ..panels.review import ReviewHandles
from ..panels.robot import RobotHandles
from ..panels.timeline import TimelineHandles
from ..panels.tuning import TuningHandles
from ..player import Player
from ..renderer import LatestWorker
from ..robot_view import RobotView
from ..scene import EpisodeScene, ObjectGhost
from ..studio import FrameView, Studio

__all__ = ["WorkstationCore"]

T = TypeVar("T")
P = TypeVar("P")


class WorkstationCore:
    """The state the workstation's parts share (set up by ``Workstation.__init__``) and its error plumbing.
    Public attributes hold the panels' handles (viser style)."""

    server: viser.ViserServer
    studio: Studio
    #: the open episode's 3D scene (None: none open)
    scene: EpisodeScene | None
    #: the robot's meshes in the 3D scene (None: no arm solved yet)
    robot_view: RobotView | None
    #: the physics check's simulated object in the 3D scene (None: no episode open)
    ghost: ObjectGhost | None
    #: the frame worker (latest wins): renders the 3D scene and the camera images of the newest frame asked for
    renderer: LatestWorker
    player: Player
    #: the last frame shown (its geometry and camera images)
    last_view: FrameView | None
    #: every error and refusal reported to the user, oldest first
    errors: list[str]
    # the panels' handles
    episodes: EpisodeHandles
    review: ReviewHandles
    tuning: TuningHandles
    cameras: CameraHandles
    robot: RobotHandles
    timeline: TimelineHandles
    physics: PhysicsHandles
    #: the physics check's per-frame plot, on the timeline
    physics_plot: viser.GuiUplotHandle
    #: warnings about the open episode a reviewer must not miss (an unclear camera convention), on top
    banner: viser.GuiMarkdownHandle
    banner_choice: Choice
    preview_on: viser.GuiCheckboxHandle
    preview_camera: Choice
    #: what the painted preview is painted over (render.background_choice)
    preview_background: Choice
    preview_image: viser.GuiImageHandle
    preview_status: viser.GuiMarkdownHandle
    views_folder: viser.GuiFolderHandle
    enlarge: Choice
    #: True while the server itself fills fields (showing state is not an edit: their callbacks do nothing)
    _editing_fields: bool
    #: cameras whose pose was edited here (their views and frustums say so)
    _edited: set[str]
    #: the re-solve that follows parameter edits once they pause (None: none scheduled)
    _solve_timer: threading.Timer | None

    def act(self, fn: Callable[[Studio], T]) -> T | None:
        """Run a studio action from a callback: errors are reported to the user, never raised into viser."""
        if self.studio.current is None:
            return None
        try:
            return fn(self.studio)
        except Exception as exc:  # noqa: BLE001 - the server keeps running
            self._report(exc)
            return None

    def _guarded(self, fn: Callable[[P], Any]) -> Callable[[P], Any]:
        """``fn`` for a studio event: an exception is reported to the user instead of lost in a worker."""

        def run(payload: P) -> Any:
            try:
                return fn(payload)
            except Exception as exc:  # noqa: BLE001 - the server keeps running
                self._report(exc)
                return None

        return run

    def _clients(self, client: viser.ClientHandle | None = None) -> list[viser.ClientHandle]:
        """``[client]``, or every connected client when None."""
        return [client] if client is not None else list(self.server.get_clients().values())

    def report_refused(self, message: str) -> None:
        """A client sent a value the server never offered (a crafted client: the page cannot): refused."""
        self.errors.append(message)
        print(f"refused: {message}", flush=True)
        for client in self._clients():
            client.add_notification("Refused", message, color="red", auto_close_seconds=10.0)

    def _report(self, exc: BaseException) -> None:
        if isinstance(exc, ReadOnlyError):  # an expected refusal (read-only folder), not a fault: no traceback
            self.errors.append(str(exc))
            print(f"refused: {exc}", flush=True)
            for client in self._clients():
                client.add_notification("Read-only folder", str(exc), color="yellow", auto_close_seconds=10.0)
            return
        text = f"{type(exc).__name__}: {exc}"
        self.errors.append(text)
        traceback.print_exception(exc)
        for client in self._clients():
            client.add_notification("Error", text, color="red", auto_close_seconds=10.0)
